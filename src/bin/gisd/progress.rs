//! Terminal progress: one indicatif bar per pipeline stage, on stderr.

use std::io::IsTerminal;

use gisd::{Analysis, Stage};
use indicatif::{ProgressBar, ProgressStyle};

/// Bar resolution (positions per stage).
const STEPS: u64 = 1000;

/// Runs `analysis` up to `until`; shows a bar per stage when `show` is set and stderr is
/// a terminal, and nothing otherwise.
pub fn run(analysis: &mut Analysis, until: Stage, show: bool) -> gisd::Result<()> {
    if !(show && std::io::stderr().is_terminal()) {
        return analysis.run(until, None);
    }
    let mut bars = StageBars::default();
    let mut callback = |stage: Stage, fraction: f64| bars.update(stage, fraction);
    let result = analysis.run(until, Some(&mut callback));
    bars.finish();
    result
}

/// The bar of the stage being run.
#[derive(Default)]
struct StageBars {
    current: Option<(Stage, ProgressBar)>,
}

impl StageBars {
    /// Moves the bar of `stage` to `fraction`, starting a new bar when the stage changes.
    /// Never cancels.
    fn update(&mut self, stage: Stage, fraction: f64) -> bool {
        if self.current.as_ref().map(|(s, _)| *s) != Some(stage) {
            self.finish();
            let style = ProgressStyle::with_template(
                "{prefix:>11} [{bar:40}] {percent:>3}%  {elapsed_precise}",
            )
            .expect("the template is valid")
            .progress_chars("=> ");
            let bar = ProgressBar::new(STEPS)
                .with_style(style)
                .with_prefix(stage.name());
            self.current = Some((stage, bar));
        }
        if let Some((_, bar)) = &self.current {
            bar.set_position((fraction.clamp(0.0, 1.0) * STEPS as f64) as u64);
        }
        true
    }

    /// Removes the current bar.
    fn finish(&mut self) {
        if let Some((_, bar)) = self.current.take() {
            bar.finish_and_clear();
        }
    }
}
