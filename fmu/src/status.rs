//! The ground floor of the crate: which standard and interface an instance runs, the FMI state
//! machine's modes, and the status of a call.

/// Which standard the instance was created through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

/// Co-simulation or model exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

/// The FMI state machine, as far as this FMU needs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// After instantiate (and reset): parameters and inputs may be set.
    Instantiated,
    /// Between enter- and exitInitializationMode.
    Initialization,
    /// Co-simulation: ready for doStep (FMI 2.0 "slaveInitialized", FMI 3.0 Step Mode).
    Step,
    /// Model exchange (and FMI 3.0 co-simulation with event mode): Event Mode.
    Event,
    /// Model exchange: Continuous-Time Mode.
    ContinuousTime,
    /// After terminate.
    Terminated,
}

impl Mode {
    /// Every mode, in the order of the state format's tags.
    pub const ALL: [Mode; 6] = [
        Mode::Instantiated,
        Mode::Initialization,
        Mode::Step,
        Mode::Event,
        Mode::ContinuousTime,
        Mode::Terminated,
    ];

    /// The tag of the mode in the state format.
    pub fn to_u8(self) -> u8 {
        Mode::ALL
            .iter()
            .position(|&m| m == self)
            .expect("every mode is in Mode::ALL") as u8
    }

    /// The mode of a state-format tag.
    pub fn from_u8(b: u8) -> Option<Mode> {
        Mode::ALL.get(b as usize).copied()
    }

    /// Past initialization: the model has been built from the parameters.
    pub fn has_model(self) -> bool {
        matches!(
            self,
            Mode::Step | Mode::Event | Mode::ContinuousTime | Mode::Terminated
        )
    }
}

/// Status, mapped by the wrappers onto fmi2Status / fmi3Status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_tags_are_those_of_the_state_format() {
        let tags: Vec<u8> = Mode::ALL.iter().map(|m| m.to_u8()).collect();
        assert_eq!(tags, [0, 1, 2, 3, 4, 5]);
        assert_eq!(Mode::from_u8(4), Some(Mode::ContinuousTime));
        assert_eq!(Mode::from_u8(6), None);
    }
}
