//! The `planner` process: `belief` and the `segments` of the same seq in, `command` out.

fn main() -> std::process::ExitCode {
    node::main(
        "planner",
        "Chooses where the robot looks next, or the grasp",
        |ctx| {
            let db = ctx.database()?;
            let models = belief::class_models(&db);
            let planner = pipeline::planner(&models, &ctx.params, None);
            let stage = pipeline::PlanStage::new(&planner, &ctx.params);
            node::serve(ctx, &stage)
        },
    )
}
