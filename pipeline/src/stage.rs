//! The `Stage` trait: what a stage reads, what it writes, what it keeps, and its one `step`.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// One stage of the method, as the graph runs it in its own process and the closed loop in one
/// process calls it: inputs of one seq and the state after the seq before give the output and
/// the state after this seq. Nothing else carries over between steps, so a repeated seq (a
/// scan sent again after a crash) gives the same output from the same state.
pub trait Stage {
    /// The process's name (and what its messages on stderr start with).
    const NAME: &'static str;
    /// The inputs of one seq: borrowed, so that a process reads them in place.
    type Input<'a>;
    type Output;
    /// What a step hands to the next one; kept per seq (on disk with `--state`).
    type State: Clone + Serialize + DeserializeOwned;

    /// The output of `seq` and the state after it, from `before`, the state after the newest
    /// seq before it (`None` at the start of a run).
    fn step(
        &self,
        seq: u64,
        input: Self::Input<'_>,
        before: Option<&Self::State>,
    ) -> (Self::Output, Self::State);

    /// What is worth saying about an output (a view not applied, a limit reached): the process
    /// prints it, the closed loop keeps it with the step.
    fn note(_output: &Self::Output) -> Option<String> {
        None
    }
}
