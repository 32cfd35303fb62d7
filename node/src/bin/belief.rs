//! The `belief` process: `registrations` and the `segments` of the same seq in, `belief` out.

fn main() -> std::process::ExitCode {
    node::main(
        "belief",
        "Keeps the hypotheses about the target and their probabilities",
        |ctx| {
            let db = ctx.database()?;
            let models = belief::class_models(&db);
            let stage = pipeline::BeliefStage::new(&models, &ctx.params);
            node::serve(ctx, &stage)
        },
    )
}
