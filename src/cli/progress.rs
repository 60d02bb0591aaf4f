//! Progress of a fit on the terminal: an indicatif bar fed by the library's
//! progress events.

use indicatif::ProgressBar;
use ratbrdf::{Progress, ProgressEvent};

pub struct Bar(pub ProgressBar);

impl Progress for Bar {
    fn event(&self, e: ProgressEvent) {
        match e {
            ProgressEvent::SizeStarted { channel, n, dt, splits } => {
                self.0.set_length(splits as u64);
                self.0.set_position(0);
                self.0.set_message(format!("channel {channel}: N = {n}, dt = {dt:.4}"));
            }
            ProgressEvent::SplitDone => self.0.inc(1),
            ProgressEvent::SizeDone { n, verdict } => {
                self.0.println(format!("  N = {n:3}: {verdict:?}"));
            }
        }
    }
}
