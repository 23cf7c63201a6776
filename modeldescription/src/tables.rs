//! Every model's table, by kind and by guid / instantiationToken.

use crate::kind::ModelKind;
use crate::table::Table;
use crate::{controller, plant, servo, tracker};

/// The plant's table.
pub fn table() -> &'static Table {
    plant::roles().table()
}

/// The table of a model.
pub fn table_of(kind: ModelKind) -> &'static Table {
    match kind {
        ModelKind::Plant => plant::roles().table(),
        ModelKind::Controller => controller::roles().table(),
        ModelKind::Servo => servo::roles().table(),
        ModelKind::Tracker => tracker::roles().table(),
    }
}

/// The table whose guid / instantiationToken is `token`.
pub fn table_by_token(token: &str) -> Option<&'static Table> {
    ModelKind::ALL
        .into_iter()
        .map(table_of)
        .find(|t| t.token() == token)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_have_distinct_tokens_and_resolve_by_token() {
        let tokens: Vec<&str> = ModelKind::ALL
            .iter()
            .map(|k| table_of(*k).token())
            .collect();
        for (i, a) in tokens.iter().enumerate() {
            for b in &tokens[i + 1..] {
                assert_ne!(a, b);
            }
            assert_eq!(table_by_token(a).unwrap().kind(), ModelKind::ALL[i]);
        }
        assert!(table_by_token("{nope}").is_none());
    }

    #[test]
    fn controller_names() {
        let t = table_of(ModelKind::Controller);
        for n in [
            "theta_ref1",
            "theta_ref3",
            "t_obs4",
            "h1",
            "h4",
            "t_min",
            "Kg",
        ] {
            assert!(t.by_name(n).is_some(), "{n}");
        }
        let s = table_of(ModelKind::Servo);
        for n in [
            "theta_meas1",
            "theta_meas3",
            "t_meas",
            "Kp",
            "Ki_neg",
            "sample_period",
        ] {
            assert!(s.by_name(n).is_some(), "{n}");
        }
        let r = table_of(ModelKind::Tracker);
        for n in [
            "q_w",
            "q_z",
            "theta_meas1",
            "t_capture",
            "seed",
            "rate",
            "latency",
        ] {
            assert!(r.by_name(n).is_some(), "{n}");
        }
    }

    #[test]
    fn every_unit_of_every_table_is_a_declared_type() {
        for kind in ModelKind::ALL {
            for v in table_of(kind).variables() {
                if let Some(t) = v.declared_type {
                    assert!(crate::FLOAT_TYPES.contains(&t), "{}: {}", v.name, t.name);
                }
            }
        }
    }
}
