//! Progress of a long batch of runs on stderr: a bar (indicatif) on a terminal, a plain line
//! at every tenth otherwise (CI logs, pipes). Safe to tick from every worker thread.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};

pub(super) enum Progress {
    Bar(ProgressBar),
    Lines {
        what: &'static str,
        total: usize,
        done: AtomicUsize,
    },
}

impl Progress {
    pub fn new(what: &'static str, total: usize) -> Self {
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(total as u64);
            if let Ok(style) = ProgressStyle::with_template(
                "{msg} {bar:40} {pos}/{len} [{elapsed_precise}, {eta} left]",
            ) {
                bar.set_style(style);
            }
            bar.set_message(what);
            Self::Bar(bar)
        } else {
            eprintln!("{what}: {total} to do");
            Self::Lines {
                what,
                total,
                done: AtomicUsize::new(0),
            }
        }
    }

    pub fn tick(&self) {
        match self {
            Self::Bar(bar) => bar.inc(1),
            Self::Lines { what, total, done } => {
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                let tenth = (*total / 10).max(1);
                if n % tenth == 0 || n == *total {
                    eprintln!("{what}: {n}/{total}");
                }
            }
        }
    }

    pub fn finish(&self) {
        if let Self::Bar(bar) = self {
            bar.finish();
        }
    }
}
