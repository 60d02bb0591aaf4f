//! Progress of a fit: an indicatif bar fed by the library's progress
//! events on a terminal, and one line per finished size on stderr when
//! stderr is not a terminal (nohup, CI logs), where a bar shows nothing.

use indicatif::ProgressBar;
use ratbrdf::{Progress, ProgressEvent};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Instant;

pub struct Bar {
    bar: ProgressBar,
    /// Print lines instead of drawing the bar.
    lines: bool,
    start: Instant,
    /// The size being tried, for the line printed when it ends.
    current: Mutex<(usize, f64)>,
}

impl Bar {
    /// A bar on a terminal, lines otherwise; nothing at all if `quiet`.
    pub fn new(bar: ProgressBar, quiet: bool) -> Bar {
        let lines = !quiet && !std::io::stderr().is_terminal();
        Bar { bar, lines, start: Instant::now(), current: Mutex::new((0, 0.0)) }
    }
}

impl Progress for Bar {
    fn event(&self, e: ProgressEvent) {
        match e {
            ProgressEvent::SizeStarted { channel, n, dt, splits } => {
                self.bar.set_length(splits as u64);
                self.bar.set_position(0);
                self.bar.set_message(format!("channel {channel}: N = {n}, dt = {dt:.4}"));
                if let Ok(mut c) = self.current.lock() {
                    *c = (channel, dt);
                }
            }
            ProgressEvent::SplitDone => self.bar.inc(1),
            ProgressEvent::SizeDone { n, verdict } => {
                if self.lines {
                    let (channel, dt) = self.current.lock().map(|c| *c).unwrap_or((0, f64::NAN));
                    note!(
                        "[{:7.1} s] channel {channel}  N = {n:3}  dt = {dt:.4}  {verdict:?}",
                        self.start.elapsed().as_secs_f64()
                    );
                } else {
                    self.bar.println(format!("  N = {n:3}: {verdict:?}"));
                }
            }
            // Comparison events: `compare` prints its own lines.
            ProgressEvent::ParametricDone { .. } | ProgressEvent::RationalStarted { .. } => {}
        }
    }
}
