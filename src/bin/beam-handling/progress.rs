//! Progress on stderr for the long commands: a bar (or a spinner for a step
//! of unknown length) when stderr is a terminal, nothing otherwise, so that
//! piped and captured output stays exactly the results.

use beam_handling::evaluation::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// Drawn only on a terminal.
fn target() -> ProgressDrawTarget {
    if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    }
}

/// A bar labelled `what` and the library observer that moves it. Clear it with
/// [`ProgressBar::finish_and_clear`] before printing the results.
pub fn bar(what: &str) -> (Progress, ProgressBar) {
    let bar = ProgressBar::with_draw_target(Some(0), target()).with_message(what.to_string());
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} jobs, {elapsed}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    let b = bar.clone();
    let observer = Progress::new(move |done, total| {
        b.set_length(total as u64);
        // Jobs finish on several threads: never move the bar back.
        if done as u64 > b.position() {
            b.set_position(done as u64);
        }
    });
    (observer, bar)
}

/// A spinner with the elapsed time, for one step of unknown length (a solve,
/// a bisection). Clear it with [`ProgressBar::finish_and_clear`].
pub fn spinner(what: String) -> ProgressBar {
    let s = ProgressBar::with_draw_target(None, target()).with_message(what);
    if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
        s.set_style(style);
    }
    if std::io::stderr().is_terminal() {
        s.enable_steady_tick(Duration::from_millis(120));
    }
    s
}
