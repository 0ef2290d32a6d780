//! Messages to the importer's logger, per log category.
//!
//! Which messages are sent (FMI 2.0 §2.1.3 and §2.1.5):
//! - a call that returns fmi2Warning, fmi2Discard, fmi2Error or fmi2Fatal
//!   has "called the logger" with its reason, so these status categories are
//!   on from fmi2Instantiate whatever `loggingOn` says (as in the Reference
//!   FMUs); the importer may still switch them off by name, or all at once
//!   with fmi2SetDebugLogging(fmi2False, 0, NULL);
//! - debug messages (logEvents) are sent only when debug logging is on:
//!   `loggingOn` of fmi2Instantiate, then fmi2SetDebugLogging, where
//!   nCategories = 0 applies loggingOn to all categories and `logAll` names
//!   them all.
//!
//! FMI 3.0 (§2.3.1) works the same way, with fmi3InstantiateCoSimulation
//! and fmi3SetDebugLogging. Where the messages go is the face's: each face
//! wraps its importer's callback in a [`Sink`] (FMI 2.0's is a C variadic
//! function taking a printf format, FMI 3.0's takes the text as is).
//! FMI gives '#' a meaning in messages (`#r12#` names a variable), so a '#'
//! of the text is doubled.

use super::description::LogCategory;
use std::ffi::{CStr, CString};

/// The FMI status codes, ordered by severity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

impl Status {
    /// The category a message of this status is filed under.
    pub(crate) fn category(self) -> Option<LogCategory> {
        match self {
            Status::Ok => None,
            Status::Warning => Some(LogCategory::logStatusWarning),
            Status::Discard => Some(LogCategory::logStatusDiscard),
            Status::Error => Some(LogCategory::logStatusError),
            Status::Fatal => Some(LogCategory::logStatusFatal),
        }
    }
}

/// Whether a category is on at fmi2Instantiate. Exhaustive over the
/// categories of the XML, so a new category needs a decision here.
fn on_at_instantiate(cat: LogCategory, logging_on: bool) -> bool {
    match cat {
        LogCategory::logStatusWarning
        | LogCategory::logStatusDiscard
        | LogCategory::logStatusError
        | LogCategory::logStatusFatal => true,
        LogCategory::logEvents | LogCategory::logAll => logging_on,
    }
}

/// Sends one escaped message to the importer (made by the face, which knows
/// its standard's callback).
pub(crate) type SendMessage = Box<dyn Fn(Status, LogCategory, &CStr)>;

/// Where messages go.
pub(crate) enum Sink {
    /// The importer's callback, called by the face with the escaped text.
    Importer(SendMessage),
    /// Unit tests record the messages instead.
    #[cfg(test)]
    Capture(std::cell::RefCell<Vec<(Status, LogCategory, String)>>),
}

pub(crate) struct Logger {
    sink: Sink,
    enabled: [bool; LogCategory::COUNT],
}

/// The message as the importer must receive it: '#' doubled, no NUL.
pub(crate) fn escape(message: &str) -> CString {
    let text = message.replace('#', "##").replace('\0', "\\0");
    CString::new(text).expect("NUL bytes were replaced")
}

impl Logger {
    pub(crate) fn new(sink: Sink, logging_on: bool) -> Logger {
        let mut enabled = [false; LogCategory::COUNT];
        for cat in LogCategory::ALL {
            enabled[cat.index()] = on_at_instantiate(cat, logging_on);
        }
        Logger { sink, enabled }
    }

    pub(crate) fn is_enabled(&self, cat: LogCategory) -> bool {
        self.enabled[cat.index()]
    }

    /// fmi2SetDebugLogging / fmi3SetDebugLogging. All names are checked before any is applied, so
    /// an unknown name changes nothing; the error names it.
    pub(crate) fn set_debug_logging(&mut self, on: bool, categories: &[&CStr]) -> Result<(), String> {
        if categories.is_empty() {
            self.enabled = [on; LogCategory::COUNT];
            return Ok(());
        }
        let mut chosen = Vec::with_capacity(categories.len());
        for name in categories {
            match LogCategory::from_name(name.to_bytes()) {
                Some(cat) => chosen.push(cat),
                None => {
                    let known: Vec<String> = LogCategory::ALL.iter().map(|c| c.name().to_string_lossy().into_owned()).collect();
                    return Err(format!(
                        "unknown log category \"{}\" (this FMU has: {})",
                        name.to_string_lossy(),
                        known.join(", ")
                    ));
                }
            }
        }
        for cat in chosen {
            if cat == LogCategory::logAll {
                self.enabled = [on; LogCategory::COUNT];
            } else {
                self.enabled[cat.index()] = on;
            }
        }
        Ok(())
    }

    /// Sends `message` if its category is on.
    pub(crate) fn log(&self, status: Status, cat: LogCategory, message: &str) {
        if !self.is_enabled(cat) {
            return;
        }
        match &self.sink {
            Sink::Importer(send) => send(status, cat, &escape(message)),
            #[cfg(test)]
            Sink::Capture(messages) => messages.borrow_mut().push((status, cat, message.to_string())),
        }
    }

    /// A message filed under its status's category.
    pub(crate) fn status(&self, status: Status, message: &str) {
        if let Some(cat) = status.category() {
            self.log(status, cat, message);
        }
    }

    #[cfg(test)]
    pub(crate) fn captured(&self) -> Vec<(Status, LogCategory, String)> {
        match &self.sink {
            Sink::Capture(m) => m.borrow().clone(),
            Sink::Importer(_) => Vec::new(),
        }
    }

    #[cfg(test)]
    pub(crate) fn capture(logging_on: bool) -> Logger {
        Logger::new(Sink::Capture(Default::default()), logging_on)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_categories_are_on_even_without_debug_logging() {
        let log = Logger::capture(false);
        log.status(Status::Error, "bad");
        log.log(Status::Ok, LogCategory::logEvents, "event");
        assert_eq!(log.captured(), vec![(Status::Error, LogCategory::logStatusError, "bad".to_string())]);
    }

    #[test]
    fn debug_logging_switches_per_category_and_all() {
        let mut log = Logger::capture(false);
        log.set_debug_logging(true, &[c"logEvents"]).unwrap();
        assert!(log.is_enabled(LogCategory::logEvents));
        log.set_debug_logging(false, &[]).unwrap();
        assert!(LogCategory::ALL.iter().all(|&c| !log.is_enabled(c)));
        log.set_debug_logging(true, &[c"logAll"]).unwrap();
        assert!(LogCategory::ALL.iter().all(|&c| log.is_enabled(c)));
        log.set_debug_logging(false, &[c"logStatusError"]).unwrap();
        assert!(!log.is_enabled(LogCategory::logStatusError));
        assert!(log.is_enabled(LogCategory::logEvents));
    }

    #[test]
    fn unknown_category_is_refused_and_changes_nothing() {
        let mut log = Logger::capture(false);
        let err = log.set_debug_logging(true, &[c"logEvents", c"logNonsense"]).unwrap_err();
        assert!(err.contains("logNonsense"), "{err}");
        assert!(!log.is_enabled(LogCategory::logEvents));
    }

    #[test]
    fn hash_is_escaped_and_nul_cannot_truncate() {
        assert_eq!(escape("a#b").as_bytes(), b"a##b");
        assert_eq!(escape("a\0b").as_bytes(), b"a\\0b");
    }
}
