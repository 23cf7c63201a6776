//! Which FMI call is allowed in which mode, written once as data: one [`Rule`] a call (the
//! Reference FMUs' `MASK_fmi2*` table is the model). [`allow`] checks a call against its rule;
//! every entry point of [`crate::instance`] starts with it.

use crate::error::{FmuError, FmuResult};
use crate::status::{FmiVersion, Interface, Mode};

use Mode::{ContinuousTime as Ct, Event, Initialization as Init, Instantiated, Step, Terminated};

/// The calls the state machine guards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    EnterStepMode,
    Terminate,
    DoStep,
    EnterEventMode,
    UpdateDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetContinuousStates,
    GetDerivatives,
    GetEventIndicators,
    GetNominals,
    /// Any get of a variable's value.
    GetValues,
    /// Setting a parameter (the message names it).
    SetParameter,
    /// Setting an input (the message names it).
    SetInput,
    GetFmuState,
}

/// Which instances a call is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Needs {
    Any,
    CoSimulation,
    ModelExchange,
    /// Model exchange, or FMI 3.0 co-simulation instantiated with eventModeUsed.
    EventMode,
}

/// The rule of one call: its name in messages, the instances it is for, and the modes it is
/// allowed in.
#[derive(Debug)]
pub struct Rule {
    pub call: Call,
    pub name: &'static str,
    pub needs: Needs,
    pub modes: &'static [Mode],
    /// The modes under FMI 3.0 where they differ (else `modes`).
    pub modes_fmi3: Option<&'static [Mode]>,
}

impl Rule {
    /// The same rule with other modes under FMI 3.0.
    const fn fmi3(self, modes: &'static [Mode]) -> Rule {
        Rule {
            modes_fmi3: Some(modes),
            ..self
        }
    }

    /// The modes the call is allowed in under `version`.
    pub fn modes_of(&self, version: FmiVersion) -> &'static [Mode] {
        match (version, self.modes_fmi3) {
            (FmiVersion::V3, Some(m)) => m,
            _ => self.modes,
        }
    }
}

const ANY_MODE: &[Mode] = &Mode::ALL;
/// Where the model's equations can be evaluated.
const EVALUATED: &[Mode] = &[Init, Event, Ct, Terminated, Step];

/// The state machine.
pub const RULES: &[Rule] = &[
    rule(
        Call::SetupExperiment,
        "setupExperiment",
        Needs::Any,
        &[Instantiated],
    ),
    rule(
        Call::EnterInitializationMode,
        "enterInitializationMode",
        Needs::Any,
        &[Instantiated],
    ),
    rule(
        Call::ExitInitializationMode,
        "exitInitializationMode",
        Needs::Any,
        &[Init],
    ),
    rule(
        Call::EnterStepMode,
        "enterStepMode",
        Needs::CoSimulation,
        &[Event],
    ),
    rule(Call::Terminate, "terminate", Needs::Any, &[Step, Event, Ct]),
    rule(Call::DoStep, "doStep", Needs::CoSimulation, &[Step]),
    // from Continuous-Time Mode (model exchange only) and, under FMI 2.0, Event Mode (its
    // model-exchange table, section 3.2.3); under FMI 3.0 from Continuous-Time or Step Mode
    // (co-simulation only; the Reference FMUs' MASK_fmi3EnterEventMode)
    rule(
        Call::EnterEventMode,
        "enterEventMode",
        Needs::EventMode,
        &[Ct, Event],
    )
    .fmi3(&[Ct, Step]),
    rule(
        Call::UpdateDiscreteStates,
        "newDiscreteStates / updateDiscreteStates",
        Needs::Any,
        &[Event],
    ),
    rule(
        Call::EnterContinuousTimeMode,
        "enterContinuousTimeMode",
        Needs::ModelExchange,
        &[Event],
    ),
    rule(
        Call::CompletedIntegratorStep,
        "completedIntegratorStep",
        Needs::ModelExchange,
        &[Ct],
    ),
    rule(Call::SetTime, "setTime", Needs::ModelExchange, &[Event, Ct]),
    rule(
        Call::SetContinuousStates,
        "setContinuousStates",
        Needs::ModelExchange,
        &[Ct],
    ),
    rule(
        Call::GetContinuousStates,
        "getContinuousStates",
        Needs::ModelExchange,
        EVALUATED,
    ),
    rule(
        Call::GetDerivatives,
        "getDerivatives",
        Needs::ModelExchange,
        EVALUATED,
    ),
    rule(
        Call::GetEventIndicators,
        "getEventIndicators",
        Needs::ModelExchange,
        EVALUATED,
    ),
    rule(
        Call::GetNominals,
        "getNominalsOfContinuousStates",
        Needs::ModelExchange,
        ANY_MODE,
    ),
    rule(
        Call::GetValues,
        "getting values",
        Needs::Any,
        &[Init, Step, Event, Ct, Terminated],
    ),
    rule(
        Call::SetParameter,
        "setting the fixed parameter",
        Needs::Any,
        &[Instantiated, Init],
    ),
    rule(
        Call::SetInput,
        "setting the input",
        Needs::Any,
        &[Instantiated, Init, Step, Event, Ct],
    ),
    rule(Call::GetFmuState, "getFMUstate", Needs::Any, ANY_MODE),
];

const fn rule(call: Call, name: &'static str, needs: Needs, modes: &'static [Mode]) -> Rule {
    Rule {
        call,
        name,
        needs,
        modes,
        modes_fmi3: None,
    }
}

/// The rule of a call ([`RULES`] lists them in the order of [`Call`]).
pub fn rule_of(call: Call) -> &'static Rule {
    &RULES[call as usize]
}

/// What the state machine knows of an instance.
#[derive(Debug, Clone, Copy)]
pub struct At {
    pub version: FmiVersion,
    pub mode: Mode,
    pub interface: Interface,
    /// FMI 3.0 co-simulation instantiated with eventModeUsed.
    pub event_mode_used: bool,
}

/// Refuse `call` unless its rule allows it at `at`: first the interface, then the mode. `subject`
/// (a variable's name) is appended to the call's name in the message.
pub fn allow(call: Call, at: At, subject: Option<&str>) -> FmuResult {
    let r = rule_of(call);
    let needs = match r.needs {
        Needs::Any => None,
        Needs::CoSimulation => Some(Interface::CoSimulation),
        Needs::ModelExchange => Some(Interface::ModelExchange),
        Needs::EventMode if at.interface == Interface::CoSimulation && at.event_mode_used => None,
        Needs::EventMode => Some(Interface::ModelExchange),
    };
    if let Some(needs) = needs.filter(|&i| i != at.interface) {
        return Err(FmuError::WrongInterface {
            call: r.name,
            needs,
            actual: at.interface,
        });
    }
    let modes = r.modes_of(at.version);
    if modes.contains(&at.mode) {
        return Ok(());
    }
    Err(FmuError::NotAllowed {
        call: match subject {
            Some(s) => format!("{} {s}", r.name),
            None => r.name.to_string(),
        },
        mode: at.mode,
        allowed: modes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(mode: Mode, interface: Interface) -> At {
        At {
            version: FmiVersion::V2,
            mode,
            interface,
            event_mode_used: false,
        }
    }

    #[test]
    fn every_call_has_its_rule_in_its_place() {
        for (i, r) in RULES.iter().enumerate() {
            assert_eq!(r.call as usize, i, "{:?}", r.call);
        }
        assert_eq!(RULES.len(), Call::GetFmuState as usize + 1);
    }

    #[test]
    fn messages_name_the_call_the_mode_and_the_allowed_modes() {
        let e = allow(
            Call::DoStep,
            at(Instantiated, Interface::CoSimulation),
            None,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "doStep is not allowed in mode Instantiated (allowed in: Step)"
        );
        let e = allow(Call::DoStep, at(Event, Interface::ModelExchange), None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "doStep needs an instance of CoSimulation, but this one was instantiated for ModelExchange"
        );
        let e = allow(
            Call::SetParameter,
            at(Step, Interface::CoSimulation),
            Some("EA"),
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("setting the fixed parameter EA is not allowed in mode Step"),
            "{e}"
        );
    }

    #[test]
    fn event_mode_is_for_model_exchange_and_co_simulation_with_event_mode() {
        let cs = at(Step, Interface::CoSimulation);
        assert!(allow(Call::EnterEventMode, cs, None).is_err());
        let with_events = At {
            version: FmiVersion::V3,
            event_mode_used: true,
            ..cs
        };
        assert!(allow(Call::EnterEventMode, with_events, None).is_ok());
        assert!(allow(Call::EnterEventMode, at(Ct, Interface::ModelExchange), None).is_ok());
    }

    #[test]
    fn enter_event_mode_from_event_mode_is_fmi2_only_and_states_are_set_in_continuous_time() {
        let me2 = at(Event, Interface::ModelExchange);
        let me3 = At {
            version: FmiVersion::V3,
            ..me2
        };
        assert!(allow(Call::EnterEventMode, me2, None).is_ok());
        let e = allow(Call::EnterEventMode, me3, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "enterEventMode is not allowed in mode Event (allowed in: ContinuousTime, Step)"
        );
        for m in [me2, me3] {
            assert!(allow(Call::SetContinuousStates, m, None).is_err());
            let ct = At { mode: Ct, ..m };
            assert!(allow(Call::SetContinuousStates, ct, None).is_ok());
            assert!(allow(Call::EnterEventMode, ct, None).is_ok());
        }
    }
}
