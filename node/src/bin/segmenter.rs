//! The `segmenter` process: `scan` in, `segments` out.

fn main() -> std::process::ExitCode {
    node::main(
        "segmenter",
        "Segments each scan into table, target and obstacles",
        |ctx| {
            let stage = pipeline::SegmentStage {
                params: ctx.params.segmenter.clone(),
            };
            node::serve(ctx, &stage)
        },
    )
}
