//! The joint as a MuJoCo model (MJCF), for users who simulate the rest of their robot in MuJoCo
//! and want to include the joint in it (`tendon-joint export mjcf`).
//!
//! What the file holds, from a [`Model`] (its layout and parameters):
//! - a body `socket` (frame F, welded to its parent) with the origin sites `origin1..N` (`O_n`),
//!   and in it a body `ball` (frame M) on a ball joint `ball`, with the link's mass at its centre of
//!   mass, the inertia `J_M` moved there (parallel axes), the joint's viscous damping, the sphere
//!   `ball` the tendons wrap on, the insertion sites `insertion1..N` (`I_n`) and a capsule that
//!   shows the link;
//! - spatial tendons `tendon1..N`: origin site, the sphere, insertion site, so that MuJoCo's
//!   length is the great-circle arc `L_n = r phi_n` of eq. 1;
//! - actuators `h1..hN` on the tendons whose control is the actuator position `h_n` (m, a pull
//!   positive): force `-k_n max(0, h_n - (L0_n - L_n))`, the unilateral elastic tendon of eqs. 2
//!   and 3 (a tension pulls the tendon shorter; the force range `[-inf, 0]` makes a slack tendon
//!   carry nothing);
//! - sensors `L1..LN` (the tendon lengths, m) and `q` (the ball's orientation quaternion, M to F);
//! - the gravity `g` (in F, which the file takes as MuJoCo's world) and an RK4 time step.
//!
//! What MuJoCo cannot say the way the model does is listed in [`Mjcf::differences`] and in a
//! comment at the top of the file: above all, MuJoCo's actuator gain is affine in its control,
//! so the stiffness is the constant `EA / (L_route + L0_n)` (the model's at `h_n = 0`), where the
//! model's `k_n = EA / (L_route + L0_n - h_n)` rises with the pull.

use crate::xml::{fmt_f64, Xml};
use tendon_joint::mechanics::stiffness;
use tendon_joint::{Mat3, Model, Vec3};

/// The wrap sphere is this much smaller than the ball, relatively: MuJoCo wraps a tendon on a
/// sphere only when both of its sites lie outside it (`mju_wrap`), and sites placed exactly on
/// the ball fall inside it by a rounding half of the time. The lengths that MuJoCo computes then
/// differ from `r phi_n` by `-WRAP_SHRINK r phi_n + (2/3) r (2 WRAP_SHRINK)^(3/2)`, below
/// 4e-11 m on the prototype's 12.5 mm ball.
pub const WRAP_SHRINK: f64 = 1e-9;

/// The body's mass (kg) when the params have no link mass (`m_link = 0`): MuJoCo refuses a
/// moving body without mass. It sits at the joint's centre, so it adds no torque while the socket
/// stays fixed.
pub const MASS_WITHOUT_LINK: f64 = 1e-9;

/// How the file is to be written.
#[derive(Debug, Clone, PartialEq)]
pub struct MjcfOptions {
    /// The model's name (the `model` attribute).
    pub name: String,
    /// MuJoCo's time step (s), `option/timestep`, with the RK4 integrator.
    pub timestep: f64,
}

impl Default for MjcfOptions {
    fn default() -> Self {
        MjcfOptions {
            name: "tendon_joint".into(),
            timestep: DEFAULT_TIMESTEP,
        }
    }
}

/// The default MuJoCo time step (s): RK4 at 1e-4 s keeps the prototype's fastest tendon mode
/// (about 500 Hz) well resolved.
pub const DEFAULT_TIMESTEP: f64 = 1e-4;

/// One tendon as the file writes it.
#[derive(Debug, Clone, PartialEq)]
pub struct MjcfTendon {
    /// The constant stiffness of its actuator (N/m), `EA / (L_route + L0_n)`.
    pub stiffness: f64,
    /// Its rest length `L0_n` (m), actuator offsets folded in (the model's).
    pub rest_length: f64,
}

/// An MJCF document and what it cannot say.
#[derive(Debug, Clone, PartialEq)]
pub struct Mjcf {
    /// The XML text.
    pub xml: String,
    /// The tendons' actuator constants.
    pub tendons: Vec<MjcfTendon>,
    /// Where the MuJoCo model departs from the library's, one sentence each.
    pub differences: Vec<String>,
}

/// Why a model cannot be written as MJCF; each names the parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum MjcfError {
    /// MuJoCo's ball joint has one damping coefficient; `B` differs between axes.
    AnisotropicDamping(Vec3),
    /// The inertia moved to the centre of mass is not a physical inertia (positive principal
    /// moments that satisfy the triangle inequality), which MuJoCo refuses.
    Inertia(String),
    /// The time step must be finite and positive.
    Timestep(f64),
}

impl std::fmt::Display for MjcfError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MjcfError::AnisotropicDamping(b) => write!(
                f,
                "damping: MuJoCo's ball joint has one damping coefficient, the params have B = ({}, {}, {}) N.m.s/rad",
                b.x, b.y, b.z
            ),
            MjcfError::Inertia(why) => write!(f, "inertia: {why}"),
            MjcfError::Timestep(dt) => {
                write!(f, "timestep: {dt} s, where a finite positive step is needed")
            }
        }
    }
}

impl std::error::Error for MjcfError {}

/// `J_M` (about the ball's centre) moved to the centre of mass `c` of mass `m`:
/// `J_c = J_M - m (|c|^2 I - c c^T)`, checked as MuJoCo checks a body's inertia.
fn inertia_at_com(j: &Mat3, m: f64, c: &Vec3) -> Result<Mat3, MjcfError> {
    let jc = j - (Mat3::identity() * c.norm_squared() - c * c.transpose()) * m;
    let mut e: Vec<f64> = jc.symmetric_eigen().eigenvalues.iter().copied().collect();
    e.sort_by(f64::total_cmp);
    let positive = e.iter().all(|x| *x > 0.0); // false for a NaN too
    if !positive || e[0] + e[1] < e[2] {
        return Err(MjcfError::Inertia(format!(
            "J_M less the link's parallel-axis part m (|c|^2 I - c c^T) has principal moments \
             {:?} kg.m^2 about the centre of mass, which is not an inertia (positive, each at most \
             the sum of the others)",
            e
        )));
    }
    Ok(jc)
}

fn v3(v: &Vec3) -> String {
    format!("{} {} {}", fmt_f64(v.x), fmt_f64(v.y), fmt_f64(v.z))
}

/// The MJCF document of `model` (see the module's documentation).
pub fn mjcf(model: &Model, options: &MjcfOptions) -> Result<Mjcf, MjcfError> {
    let p = model.params();
    let layout = model.layout();
    let r = layout.radius();
    if !(options.timestep.is_finite() && options.timestep > 0.0) {
        return Err(MjcfError::Timestep(options.timestep));
    }
    if p.damping.x != p.damping.y || p.damping.y != p.damping.z {
        return Err(MjcfError::AnisotropicDamping(p.damping));
    }
    let (mass, com) = if p.link_mass > 0.0 {
        (p.link_mass, p.com)
    } else {
        (MASS_WITHOUT_LINK, Vec3::zeros())
    };
    let jc = inertia_at_com(&p.inertia, if p.link_mass > 0.0 { mass } else { 0.0 }, &com)?;
    let tendons: Vec<MjcfTendon> = model
        .rest_lengths()
        .iter()
        .map(|&l0| MjcfTendon {
            stiffness: stiffness(p.ea, p.l_route, l0, 0.0),
            rest_length: l0,
        })
        .collect();

    let mut differences = vec![
        format!(
            "stiffness: constant, EA / (L_route + L0_n) = {} N/m (the model's at h_n = 0); the \
             model's k_n = EA / (L_route + L0_n - h_n) is higher by h_n / (L_route + L0_n - h_n) \
             at a pull h_n (MuJoCo's actuator gain is affine in its control)",
            tendons
                .iter()
                .map(|t| format!("{:.1}", t.stiffness))
                .collect::<Vec<_>>()
                .join(" / ")
        ),
        format!(
            "wrapping: the tendons wrap on a sphere of radius r (1 - {WRAP_SHRINK:e}), so that \
             MuJoCo wraps sites lying on the ball; its lengths are r phi_n within {:.1e} m",
            WRAP_SHRINK * r * std::f64::consts::PI
        ),
    ];
    if !p.gyroscopic {
        differences.push(
            "gyroscopic: the params set gamma = 0 (the paper's simplification); MuJoCo always \
             keeps omega x (J_F omega)"
                .into(),
        );
    }
    if p.friction.is_on() {
        differences.push(format!(
            "friction: left out (mu_s = {}, mu_k = {}); MuJoCo's frictionloss is a constant \
             torque, the model's ball-socket friction grows with the tendons' load",
            p.friction.mu_static, p.friction.mu_kinetic
        ));
    }

    let n = layout.len();
    let mut x = Xml::new();
    x.start("mujoco", &[("model", options.name.clone())]);
    x.comment(&format!(
        " {} by tendon-joint {}: the tendon-driven spherical joint (eqs. 1-3, 7). Controls h1..h{n} \
         are the actuator positions h_n (m); an external torque on the ball goes into \
         xfrc_applied of body ball. Differences from the library's model: {} ",
        options.name,
        env!("CARGO_PKG_VERSION"),
        differences.join("; ")
    ));
    x.empty(
        "option",
        &[
            ("timestep", fmt_f64(options.timestep)),
            ("integrator", "RK4".into()),
            ("gravity", v3(&p.gravity)),
        ],
    );
    x.start("default", &[]);
    x.empty(
        "site",
        &[
            ("size", fmt_f64(r / 25.0)),
            ("rgba", "0.9 0.2 0.2 1".into()),
        ],
    );
    x.empty(
        "tendon",
        &[
            ("width", fmt_f64(r / 50.0)),
            ("rgba", "0.1 0.3 0.9 1".into()),
        ],
    );
    x.end("default");
    x.start("worldbody", &[]);
    x.start("body", &[("name", "socket".into())]);
    for (k, o) in layout.origins().iter().enumerate() {
        x.empty(
            "site",
            &[("name", format!("origin{}", k + 1)), ("pos", v3(o))],
        );
    }
    x.start("body", &[("name", "ball".into())]);
    x.empty(
        "joint",
        &[
            ("name", "ball".into()),
            ("type", "ball".into()),
            ("damping", fmt_f64(p.damping.x)),
        ],
    );
    x.empty(
        "inertial",
        &[
            ("pos", v3(&com)),
            ("mass", fmt_f64(mass)),
            (
                "fullinertia",
                [
                    jc[(0, 0)],
                    jc[(1, 1)],
                    jc[(2, 2)],
                    jc[(0, 1)],
                    jc[(0, 2)],
                    jc[(1, 2)],
                ]
                .map(fmt_f64)
                .join(" "),
            ),
        ],
    );
    // visual only: no contacts, no mass (the body's inertial element is explicit)
    x.empty(
        "geom",
        &[
            ("name", "ball".into()),
            ("type", "sphere".into()),
            ("size", fmt_f64(r * (1.0 - WRAP_SHRINK))),
            ("contype", "0".into()),
            ("conaffinity", "0".into()),
            ("rgba", "0.75 0.75 0.78 0.5".into()),
        ],
    );
    let c = p.com.norm();
    if p.link_mass > 0.0 && c > r {
        let u = p.com / c;
        x.empty(
            "geom",
            &[
                ("name", "link".into()),
                ("type", "capsule".into()),
                (
                    "fromto",
                    format!("{} {}", v3(&(u * r)), v3(&(u * (2.0 * c - r)))),
                ),
                ("size", fmt_f64(r / 4.0)),
                ("contype", "0".into()),
                ("conaffinity", "0".into()),
                ("rgba", "0.6 0.6 0.65 1".into()),
            ],
        );
    }
    for (k, i) in layout.insertions().iter().enumerate() {
        x.empty(
            "site",
            &[("name", format!("insertion{}", k + 1)), ("pos", v3(i))],
        );
    }
    x.end("body");
    x.end("body");
    x.end("worldbody");
    x.start("tendon", &[]);
    for k in 1..=n {
        x.start("spatial", &[("name", format!("tendon{k}"))]);
        x.empty("site", &[("site", format!("origin{k}"))]);
        x.empty("geom", &[("geom", "ball".into())]);
        x.empty("site", &[("site", format!("insertion{k}"))]);
        x.end("spatial");
    }
    x.end("tendon");
    x.start("actuator", &[]);
    for (k, t) in tendons.iter().enumerate() {
        // force = gain ctrl + bias0 + bias1 L = k (L0 - h - L), clamped to [-inf, 0]
        x.empty(
            "general",
            &[
                ("name", format!("h{}", k + 1)),
                ("tendon", format!("tendon{}", k + 1)),
                ("ctrllimited", "false".into()),
                ("forcelimited", "true".into()),
                ("forcerange", "-inf 0".into()),
                ("gaintype", "fixed".into()),
                ("gainprm", fmt_f64(-t.stiffness)),
                ("biastype", "affine".into()),
                (
                    "biasprm",
                    format!(
                        "{} {} 0",
                        fmt_f64(t.stiffness * t.rest_length),
                        fmt_f64(-t.stiffness)
                    ),
                ),
            ],
        );
    }
    x.end("actuator");
    x.start("sensor", &[]);
    for k in 1..=n {
        x.empty(
            "tendonpos",
            &[("name", format!("L{k}")), ("tendon", format!("tendon{k}"))],
        );
    }
    x.empty(
        "framequat",
        &[
            ("name", "q".into()),
            ("objtype", "body".into()),
            ("objname", "ball".into()),
        ],
    );
    x.end("sensor");
    x.end("mujoco");
    Ok(Mjcf {
        xml: x.finish(),
        tendons,
        differences,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tendon_joint::Params;

    #[test]
    fn the_prototype_writes_and_names_its_parts() {
        let m = mjcf(&Model::prototype(), &MjcfOptions::default()).unwrap();
        for name in [
            "name=\"origin4\"",
            "name=\"insertion1\"",
            "name=\"tendon3\"",
            "name=\"h2\"",
            "name=\"L4\"",
            "type=\"ball\"",
        ] {
            assert!(m.xml.contains(name), "{name} missing");
        }
        assert_eq!(m.tendons.len(), 4);
        // the stiffness at h = 0 is the model's
        let p = Params::prototype();
        let l0 = Model::prototype().rest_lengths()[0];
        assert_eq!(m.tendons[0].stiffness, p.ea / (p.l_route + l0));
        // one comment, which holds no "--"
        let (_, rest) = m.xml.split_once("<!--").unwrap();
        let (comment, rest) = rest.split_once("-->").unwrap();
        assert!(!comment.contains("--") && !rest.contains("<!--"));
    }

    #[test]
    fn the_inertia_moves_to_the_centre_of_mass() {
        let p = Params::prototype();
        let jc = inertia_at_com(&p.inertia, p.link_mass, &p.com).unwrap();
        // back to the centre by the parallel-axis theorem, from the other side
        let c = p.com;
        let back = jc + (Mat3::identity() * c.dot(&c) - c * c.transpose()) * p.link_mass;
        assert!((back - p.inertia).norm() <= 1e-18);
        // the link's own inertia about its centre is far smaller than about the ball's centre
        assert!(jc[(1, 1)] < p.inertia[(1, 1)] / 2.0);
    }

    #[test]
    fn what_mujoco_cannot_hold_is_refused_by_name() {
        let mut p = Params::prototype();
        p.damping.y *= 2.0;
        let e = mjcf(&Model::new(p).unwrap(), &MjcfOptions::default()).unwrap_err();
        assert!(e.to_string().starts_with("damping:"), "{e}");
        let mut p = Params::prototype();
        p.link_mass *= 100.0; // c's parallel-axis part then exceeds J_M
        let e = mjcf(&Model::new(p).unwrap(), &MjcfOptions::default()).unwrap_err();
        assert!(e.to_string().starts_with("inertia:"), "{e}");
        let bad = MjcfOptions {
            timestep: 0.0,
            ..Default::default()
        };
        let e = mjcf(&Model::prototype(), &bad).unwrap_err();
        assert!(e.to_string().starts_with("timestep:"), "{e}");
    }

    #[test]
    fn what_mujoco_does_differently_is_listed() {
        let mut p = Params::prototype();
        p.gyroscopic = false;
        p.friction = tendon_joint::Friction {
            mu_static: 0.2,
            mu_kinetic: 0.1,
        };
        let m = mjcf(&Model::new(p).unwrap(), &MjcfOptions::default()).unwrap();
        let all = m.differences.join("\n");
        assert!(
            all.contains("gyroscopic:") && all.contains("friction:"),
            "{all}"
        );
        assert!(m.xml.contains("friction: left out"));
    }
}
