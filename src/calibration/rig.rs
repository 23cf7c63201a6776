//! [`RigParams`]: a rig's model, the [`Params`] of eq. 7 with the actuator zero offsets, and its
//! params file (TOML or JSON, by extension), which `tendon-joint ... --params FILE` loads.

use super::error::CalibrationError;
use crate::files::line_of;
use crate::{Model, Params};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A rig's parameters: the joint's [`Params`], whose file is the params file (the same fields).
///
/// The rig's encoders read `h_cmd`; the tendon is displaced by `h_cmd + h0_n` (m, a pull
/// positive), with `h0_n` the [`Params::actuator_offsets`]: the paper's "tendon tensions were not
/// initialized in a manner that made them known to the controller" (section III.A), as a length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RigParams {
    /// The joint's parameters (layout, EA, inertia, damping, gravity, friction, tolerance,
    /// actuator offsets).
    pub params: Params,
}

impl RigParams {
    /// The prototype ([`Params::prototype`]) with no offsets.
    pub fn prototype() -> RigParams {
        RigParams::nominal(Params::prototype())
    }

    /// `params` as they are (their offsets, if any).
    pub fn nominal(params: Params) -> RigParams {
        RigParams { params }
    }

    /// The actuator offsets `h0_n` (m), one per tendon (zeros when the params give none).
    pub fn offsets(&self) -> Vec<f64> {
        (0..self.params.layout.len())
            .map(|n| self.params.actuator_offset(n))
            .collect()
    }

    /// Builds the model, which checks every parameter (the offsets: one per tendon or none, finite).
    pub fn model(&self) -> Result<Model, CalibrationError> {
        Ok(Model::new(self.params.clone())?)
    }

    /// Loads a params file (`.json` by extension, anything else as TOML); refused, naming the
    /// file, when it cannot be read or parsed or does not make a valid model.
    pub fn load(path: &Path) -> Result<RigParams, CalibrationError> {
        let p = path.display().to_string();
        let text = super::error::read_text(path)?;
        let parsed = if is_json(path) {
            serde_json::from_str::<RigParams>(&text).map_err(|e| (e.line(), e.to_string()))
        } else {
            toml::from_str::<RigParams>(&text).map_err(|e| {
                let line = e.span().map_or(0, |s| line_of(&text, s.start));
                (line, e.message().to_string())
            })
        };
        let rig = parsed.map_err(|(line, message)| CalibrationError::Parse {
            path: p.clone(),
            line,
            message,
        })?;
        rig.model().map_err(|e| CalibrationError::Parse {
            path: p,
            line: 0,
            message: e.to_string(),
        })?;
        Ok(rig)
    }

    /// Saves the params file (`.json` by extension, else TOML).
    pub fn save(&self, path: &Path) -> Result<(), CalibrationError> {
        std::fs::write(path, self.to_text(is_json(path))).map_err(|source| CalibrationError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// The params file's text, JSON or TOML.
    pub fn to_text(&self, json: bool) -> String {
        if json {
            serde_json::to_string_pretty(self).expect("parameters serialise to JSON")
        } else {
            toml::to_string(self).expect("parameters serialise to TOML")
        }
    }
}

fn is_json(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "json")
}

/// How far a virtual rig's hidden truth departs from its nominal parameters
/// ([`RigParams::perturbed`]); the defaults are the calibration issue's acceptance case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Departure {
    /// Every origin and insertion moved along a random tangent by a distance uniform in [0, this] (m).
    pub point: f64,
    /// Every actuator offset uniform in [-this, this] (m).
    pub offset: f64,
    /// EA multiplied by this.
    pub ea_factor: f64,
    /// B multiplied by this.
    pub damping_factor: f64,
    /// The truth's friction (mu_s, mu_k).
    pub friction: crate::Friction,
    /// Each of the tracker's registrations turned about a random axis by an angle uniform in
    /// [0, this] (rad); 0 (the default) keeps the nominal's.
    pub registration: f64,
}

impl Default for Departure {
    /// Points by up to 1 mm, offsets up to +/-0.5 mm, EA -30 %, B x2, friction 0.3 / 0.25.
    fn default() -> Self {
        Departure {
            point: 1e-3,
            offset: 0.5e-3,
            ea_factor: 0.7,
            damping_factor: 2.0,
            friction: crate::Friction {
                mu_static: 0.3,
                mu_kinetic: 0.25,
            },
            registration: 0.0,
        }
    }
}

impl RigParams {
    /// A hidden truth for a virtual rig: `self` departed from as `departure` says, seeded.
    pub fn perturbed(
        &self,
        departure: &Departure,
        seed: u64,
    ) -> Result<RigParams, CalibrationError> {
        use crate::analysis::sensitivity::tangent_basis;
        use crate::control::tracker::Xoshiro256pp;
        let mut rng = Xoshiro256pp::seed_from_u64(seed);
        let mut truth = self.clone();
        let p = &mut truth.params;
        let r = p.layout.radius();
        let mut moved = |pts: &[crate::Vec3]| -> Vec<crate::Vec3> {
            pts.iter()
                .map(|x| {
                    let (e1, e2) = tangent_basis(x);
                    let a = 2.0 * std::f64::consts::PI * rng.uniform();
                    let d = departure.point * rng.uniform();
                    (x + (e1 * a.cos() + e2 * a.sin()) * d).normalize() * r
                })
                .collect()
        };
        let origins = moved(p.layout.origins());
        let insertions = moved(p.layout.insertions());
        p.layout = crate::Layout::new(r, origins, insertions).map_err(crate::ModelError::from)?;
        let mut offsets = truth.offsets();
        for o in offsets.iter_mut() {
            *o += departure.offset * (2.0 * rng.uniform() - 1.0);
        }
        let p = &mut truth.params;
        p.actuator_offsets = offsets;
        p.ea *= departure.ea_factor;
        p.damping *= departure.damping_factor;
        p.friction = departure.friction;
        if departure.registration > 0.0 {
            // drawn after the rest, so that a truth's other departures do not depend on it
            let mut turn = |v: [f64; 3]| -> [f64; 3] {
                let axis = loop {
                    let a = crate::Vec3::new(rng.normal(), rng.normal(), rng.normal());
                    if a.norm() > 1e-9 {
                        break a.normalize();
                    }
                };
                let q = nalgebra::UnitQuaternion::from_scaled_axis(
                    axis * (departure.registration * rng.uniform()),
                ) * nalgebra::UnitQuaternion::from_scaled_axis(crate::Vec3::from(v));
                q.scaled_axis().into()
            };
            p.registration.base = turn(p.registration.base);
            p.registration.marker = turn(p.registration.marker);
        }
        truth.model()?;
        Ok(truth)
    }
}
