//! The FMU binary (filled by the FMU work).
