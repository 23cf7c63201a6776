//! What every subcommand prints through: its error type, and JSON or text output.

use serde_json::{json, Value};

/// The error of a subcommand: any library error, or a message, printed as it says.
pub type CliResult<T = ()> = Result<T, Box<dyn std::error::Error + Send + Sync>>;

/// A 3 x N matrix as JSON rows.
pub fn rows(m: &nalgebra::Matrix3xX<f64>) -> Value {
    json!((0..3)
        .map(|r| m.row(r).iter().copied().collect::<Vec<f64>>())
        .collect::<Vec<_>>())
}

/// The output of a subcommand: pretty JSON with `--json`, else one `key value` line per field.
pub fn print_value(v: &Value, json: bool) {
    if json {
        println!("{}", serde_json::to_string_pretty(v).expect("JSON"));
    } else if let Value::Object(map) = v {
        for (k, val) in map {
            println!("{k:20} {val}");
        }
    }
}
