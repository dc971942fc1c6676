//! Faults injected into a commit, for the tests: the `k`-th step (a move of the undo log, or a
//! step of the exchange) fails, as a full disk or a vanished folder would, or the process
//! "dies" there (no undo: the next writer must clean up). And a switch that turns the exchange
//! off, to test the undo log. Outside the tests every step is `Ok`.

use super::OutputError;
use std::cell::Cell;
use std::path::Path;

thread_local! {
    static AT: Cell<Option<(usize, bool)>> = const { Cell::new(None) };
    static KILLED: Cell<bool> = const { Cell::new(false) };
    static NO_EXCHANGE: Cell<bool> = const { Cell::new(false) };
}

/// Whether this thread's commits may exchange folders.
pub fn exchange_enabled() -> bool {
    !NO_EXCHANGE.with(|o| o.get())
}

/// Turn the exchange off (`true`) or on for this thread's commits.
#[cfg(test)]
pub fn disable_exchange(off: bool) {
    NO_EXCHANGE.with(|o| o.set(off));
}

/// Make the `k`-th move (from 0) of this thread's next commit fail, as an error or as a
/// kill.
#[cfg(test)]
pub fn fail_at(k: usize, kill: bool) {
    AT.with(|a| a.set(Some((k, kill))));
    KILLED.with(|c| c.set(false));
}

/// Whether the injected fault was a kill.
#[cfg(test)]
pub fn killed() -> bool {
    KILLED.with(|c| c.get())
}

/// Before each move.
pub fn step(at: &Path) -> Result<(), OutputError> {
    if !cfg!(test) {
        return Ok(());
    }
    match AT.with(|a| a.get()) {
        Some((0, kill)) => {
            AT.with(|a| a.set(None));
            KILLED.with(|c| c.set(kill));
            Err(OutputError::file(at, "injected fault"))
        }
        Some((k, kill)) => {
            AT.with(|a| a.set(Some((k - 1, kill))));
            Ok(())
        }
        None => Ok(()),
    }
}
