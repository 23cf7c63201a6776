//! The importer's logger, and which log categories reach it.

use crate::error::{FmuError, FmuResult};
use crate::status::Status;

/// Log categories (bit flags); names as in modelDescription.xml.
pub mod category {
    pub const ERROR: u8 = 1;
    pub const WARNING: u8 = 2;
    pub const EVENTS: u8 = 4;
    pub const CALLS: u8 = 8;
    pub const ALL: u8 = ERROR | WARNING | EVENTS | CALLS;
    /// Bit of a category name.
    pub fn from_name(name: &str) -> Option<u8> {
        Some(match name {
            "logStatusError" => ERROR,
            "logStatusWarning" => WARNING,
            "logEvents" => EVENTS,
            "logCalls" => CALLS,
            _ => return None,
        })
    }
    /// Name of a single category bit.
    pub fn name(bit: u8) -> &'static str {
        match bit {
            ERROR => "logStatusError",
            WARNING => "logStatusWarning",
            EVENTS => "logEvents",
            _ => "logCalls",
        }
    }
}

/// Where log messages go: (status, category, message). Set by the wrapper at instantiation.
pub type LogSink = Box<dyn Fn(Status, &str, &str)>;

/// The logger of one instance.
pub struct Logger {
    sink: Option<LogSink>,
    categories: u8,
}

impl Logger {
    /// `logging_on`: every category; otherwise errors and warnings only.
    pub fn new(sink: Option<LogSink>, logging_on: bool) -> Logger {
        Logger {
            sink,
            categories: if logging_on {
                category::ALL
            } else {
                category::ERROR | category::WARNING
            },
        }
    }

    /// True if messages of this category go to the logger.
    pub fn logs(&self, cat: u8) -> bool {
        self.categories & cat != 0 && self.sink.is_some()
    }

    /// Log a message of a category (dropped when the category is off).
    pub fn log(&self, status: Status, cat: u8, message: &str) {
        if self.logs(cat) {
            if let Some(sink) = &self.sink {
                sink(status, category::name(cat), message);
            }
        }
    }

    /// Log a message of category logEvents, built only when the category is on.
    pub fn event(&self, message: impl FnOnce() -> String) {
        if self.logs(category::EVENTS) {
            self.log(Status::Ok, category::EVENTS, &message());
        }
    }

    /// Log an error or warning in the category its status belongs to.
    pub fn status(&self, status: Status, message: &str) {
        let cat = if status >= Status::Discard {
            category::ERROR
        } else {
            category::WARNING
        };
        self.log(status, cat, message);
    }

    /// fmi2SetDebugLogging / fmi3SetDebugLogging. With no categories, `on` switches all categories
    /// on, and off switches the debug categories (logEvents, logCalls) off: errors and warnings still
    /// reach the logger unless they are switched off by name.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> FmuResult {
        if categories.is_empty() {
            if on {
                self.categories = category::ALL;
            } else {
                self.categories &= !(category::EVENTS | category::CALLS);
            }
            return Ok(());
        }
        let mut bits = 0;
        for c in categories {
            bits |= category::from_name(c).ok_or_else(|| FmuError::UnknownCategory(c.clone()))?;
        }
        if on {
            self.categories |= bits;
        } else {
            self.categories &= !bits;
        }
        Ok(())
    }
}
