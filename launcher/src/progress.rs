//! The one look of a counting progress bar: `[bar] 3/8 episodes  12s (eta 20s)`, hidden when
//! not wanted (tests, library callers) and drawn only on a terminal (indicatif's rule).

use indicatif::{ProgressBar, ProgressStyle};

/// A bar counting `len` things called `what`.
pub fn counting(len: u64, what: &str, visible: bool) -> ProgressBar {
    let bar = if visible {
        ProgressBar::new(len)
    } else {
        ProgressBar::hidden()
    };
    let template = format!("{{bar:40}} {{pos}}/{{len}} {what}  {{elapsed}} (eta {{eta}}) {{msg}}");
    bar.set_style(
        ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}
