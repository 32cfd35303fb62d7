//! The `belief` process: `registrations` and the `segments` of the same seq in, `belief` out.

fn main() -> std::process::ExitCode {
    node::main(
        "belief",
        "Keeps the hypotheses about the target and their probabilities",
        |ctx| {
            let (_, derived) = ctx.derived("belief", pipeline::Parts::BELIEF)?;
            let stage = pipeline::BeliefStage::new(&derived.models, &ctx.params);
            node::serve(ctx, &stage)
        },
    )
}
