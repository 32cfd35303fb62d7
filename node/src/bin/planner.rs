//! The `planner` process: `belief` and the `segments` of the same seq in, `command` out.

fn main() -> std::process::ExitCode {
    node::main(
        "planner",
        "Chooses where the robot looks next, or the grasp",
        |ctx| {
            let (_, derived) = ctx.derived("planner", pipeline::Parts::PLANNER)?;
            let planner = pipeline::planner(&derived, &ctx.params, None);
            let stage = pipeline::PlanStage::new(&planner, &ctx.params);
            node::serve(ctx, &stage)
        },
    )
}
