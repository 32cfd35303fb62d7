//! The `registrar` process: `segments` in, `registrations` out. The first view of a run gets
//! SAC-IA and ICP for every class, later ones ICP from the fits after the view before.

fn main() -> std::process::ExitCode {
    node::main(
        "registrar",
        "Registers every database class to the target segment",
        |ctx| {
            let (_, derived) = ctx.derived("registrar", pipeline::Parts::REGISTRAR)?;
            let stage = pipeline::RegisterStage::new(derived.templates, &ctx.params);
            node::serve(ctx, &stage)
        },
    )
}
