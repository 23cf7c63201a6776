//! Bad layouts, parameters and inputs give typed errors that name the culprit.

use tendon_joint::geometry::layout::{LayoutError, Point};
use tendon_joint::{Inputs, Layout, Model, ModelError, Params, StepError, Vec3};

fn proto_points() -> (Vec<Vec3>, Vec<Vec3>) {
    let l = Layout::prototype();
    (l.origins().to_vec(), l.insertions().to_vec())
}

#[test]
fn layout_errors_are_typed_and_named() {
    let (o, i) = proto_points();
    let r = 0.0125;
    assert_eq!(
        Layout::new(0.0, o.clone(), i.clone()).unwrap_err(),
        LayoutError::Radius(0.0)
    );
    assert!(matches!(
        Layout::new(f64::NAN, o.clone(), i.clone()),
        Err(LayoutError::Radius(_))
    ));
    assert_eq!(
        Layout::new(r, o[..3].to_vec(), i[..3].to_vec()).unwrap_err(),
        LayoutError::TooFewTendons(3)
    );
    let mut bad = o.clone();
    bad[1].y = f64::NAN;
    let e = Layout::new(r, bad, i.clone()).unwrap_err();
    assert!(matches!(
        e,
        LayoutError::NotFinite {
            tendon: 2,
            point: Point::Origin,
            axis: 'y',
            ..
        }
    ));
    assert_eq!(e.parameter(), "O2_y");
    let mut off = i.clone();
    off[2] *= 1.0 + 1e-8;
    let e = Layout::new(r, o.clone(), off).unwrap_err();
    assert!(
        matches!(
            e,
            LayoutError::OffSphere {
                tendon: 3,
                point: Point::Insertion,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.parameter(), "I3");
    // within 1e-9 relative is accepted
    let mut near = i.clone();
    near[2] *= 1.0 + 5e-10;
    assert!(Layout::new(r, o.clone(), near).is_ok());
    // singular at home: insertion 4 on its origin's diameter
    let mut sing = i.clone();
    sing[3] = -o[3];
    let e = Layout::new(r, o.clone(), sing).unwrap_err();
    assert!(
        matches!(e, LayoutError::SingularAtHome { tendon: 4, .. }),
        "{e}"
    );
    // no force closure: all insertions twisted the same way, so no tendon can roll the other way.
    // A valid geometry, but the model refuses it, and so do the layout files.
    let twistless = Layout::symmetric(r, 4, 1.8, 0.7, 0.0).unwrap();
    let e = Model::new(Params {
        layout: twistless.clone(),
        ..Params::prototype()
    })
    .unwrap_err();
    assert_eq!(e, ModelError::Layout(LayoutError::NoForceClosureAtHome));
    assert!(e.to_string().contains("eq. 8"));
    assert_eq!(e.parameter(), "O1..ON/I1..IN");
    let e = Layout::from_toml_str(&twistless.to_toml_string()).unwrap_err();
    assert!(e.to_string().contains("eq. 8"), "{e}");
}

#[test]
fn layout_files_round_trip() {
    let l = Layout::prototype();
    let close = |a: &Layout, b: &Layout| {
        a.radius() == b.radius()
            && a.origins()
                .iter()
                .zip(b.origins())
                .all(|(x, y)| (x - y).norm() <= 1e-18)
            && a.insertions()
                .iter()
                .zip(b.insertions())
                .all(|(x, y)| (x - y).norm() <= 1e-18)
    };
    assert!(close(
        &Layout::from_toml_str(&l.to_toml_string()).unwrap(),
        &l
    ));
    assert_eq!(Layout::from_json_str(&l.to_json_string()).unwrap(), l);
    let dir = std::env::temp_dir().join(format!("tj-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["l.toml", "l.json"] {
        let p = dir.join(name);
        l.save(&p).unwrap();
        assert!(close(&Layout::load(&p).unwrap(), &l), "{name}");
    }
    // a file with an invalid layout is refused with the layout's reason
    std::fs::write(
        dir.join("bad.json"),
        r#"{"radius": -1, "origins": [], "insertions": []}"#,
    )
    .unwrap();
    let e = Layout::load(&dir.join("bad.json")).unwrap_err();
    assert!(e.to_string().contains("radius"), "{e}");
    // a TOML error names its line, as a JSON one does
    let text = l.to_toml_string();
    let cut = text.rfind(']').unwrap();
    std::fs::write(dir.join("bad.toml"), &text[..cut]).unwrap();
    let e = Layout::load(&dir.join("bad.toml")).unwrap_err().to_string();
    let last = text[..cut].lines().count();
    assert!(e.contains(&format!("line {last}")), "{e}");
    // and a misspelt key is refused by name
    std::fs::write(dir.join("typo.toml"), text.replace("radius", "raduis")).unwrap();
    let e = Layout::load(&dir.join("typo.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("raduis"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn model_errors_name_the_parameter() {
    let cases: Vec<(Params, &str)> = vec![
        (
            Params {
                ea: -1.0,
                ..Params::prototype()
            },
            "EA",
        ),
        (
            Params {
                l_route: f64::NAN,
                ..Params::prototype()
            },
            "L_route",
        ),
        (
            Params {
                damping: Vec3::new(0.0, -1.0, 0.0),
                ..Params::prototype()
            },
            "B_y",
        ),
        (
            Params {
                link_mass: -0.1,
                ..Params::prototype()
            },
            "m_link",
        ),
        (
            Params {
                gravity: Vec3::new(0.0, 0.0, f64::INFINITY),
                ..Params::prototype()
            },
            "g_z",
        ),
    ];
    for (p, name) in cases {
        let e = Model::new(p).unwrap_err();
        assert_eq!(e.parameter(), name, "{e}");
        assert!(e.to_string().contains(name));
    }
    let mut p = Params::prototype();
    p.inertia[(0, 1)] = 1e-6;
    assert_eq!(
        Model::new(p.clone()).unwrap_err().parameter(),
        "J_xy",
        "asymmetric"
    );
    p.inertia[(1, 0)] = 1e-3; // symmetric but not positive definite
    p.inertia[(0, 1)] = 1e-3;
    assert!(matches!(
        Model::new(p).unwrap_err(),
        ModelError::Parameter { .. }
    ));
}

#[test]
fn bad_inputs_are_refused_and_the_state_is_kept() {
    let model = Model::prototype();
    let mut state = model.initial_state([0.0; 3], Vec3::zeros());
    let before = state;
    let mut inputs = Inputs::zeros(4);
    inputs.h[2] = f64::NAN;
    let e = model.step(&mut state, 1e-3, &inputs).unwrap_err();
    assert_eq!(e.to_string(), "h3 = NaN is not finite");
    assert_eq!(state, before);
    inputs.h[2] = 0.0;
    inputs.tau_ext.y = f64::INFINITY;
    let e = model.step(&mut state, 1e-3, &inputs).unwrap_err();
    assert!(matches!(&e, StepError::NotFinite { name, .. } if name == "tau_ext_y"));
    inputs.tau_ext.y = 0.0;
    assert_eq!(
        model.step(&mut state, 0.0, &inputs).unwrap_err(),
        StepError::BadStep(0.0)
    );
    assert!(matches!(
        model.step(&mut state, f64::NAN, &inputs),
        Err(StepError::BadStep(_))
    ));
    let e = model.step(&mut state, 1e-3, &Inputs::zeros(3)).unwrap_err();
    assert_eq!(
        e,
        StepError::WrongLength {
            expected: 4,
            got: 3
        }
    );
    inputs.h[0] = 10.0; // beyond the tendon's whole length
    assert!(matches!(
        model.step(&mut state, 1e-3, &inputs),
        Err(StepError::NoFreeLength { tendon: 1, .. })
    ));
    assert_eq!(state, before);
    let e = model
        .derivatives(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &Inputs::zeros(4))
        .unwrap_err();
    assert!(matches!(&e, StepError::NotFinite { name, .. } if name == "q_w"));
}
