//! documentation/index.html of the FMUs, generated from the variable table and the library.

use crate::error::XtaskError;
use modeldescription::{table, vr, Causality, Start, LOG_CATEGORIES, UNITS};
use tendon_joint::scenario::{run, Reference, Scenario};
use tendon_joint::{Inputs, Model, Params, Vec3};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e-3 && x.abs() < 1e5 {
        let s = format!("{x:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{x:.4e}")
    }
}

/// One polyline series: (label, colour, points).
type Series<'a> = (&'a str, &'a str, Vec<(f64, f64)>);

/// A small self-contained SVG line plot (no fonts or libraries needed: the browser renders text).
fn svg_plot(title: &str, y_label: &str, series: &[Series], x_max: f64) -> String {
    let (w, h) = (760.0, 300.0);
    let (l, r, t, b) = (70.0, 150.0, 30.0, 40.0);
    let pw = w - l - r;
    let ph = h - t - b;
    let mut y_min = f64::INFINITY;
    let mut y_max = f64::NEG_INFINITY;
    for (_, _, pts) in series {
        for &(_, y) in pts {
            y_min = y_min.min(y);
            y_max = y_max.max(y);
        }
    }
    if !(y_min.is_finite() && y_max.is_finite()) || y_max <= y_min {
        y_min -= 1.0;
        y_max += 1.0;
    }
    let pad = 0.05 * (y_max - y_min);
    y_min -= pad;
    y_max += pad;
    let sx = |x: f64| l + pw * x / x_max;
    let sy = |y: f64| t + ph * (1.0 - (y - y_min) / (y_max - y_min));
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">
<rect x="{l}" y="{t}" width="{pw}" height="{ph}" fill="white" stroke="black"/>
<text x="{}" y="18" text-anchor="middle" font-size="14">{}</text>
"#,
        l + pw / 2.0,
        esc(title)
    );
    for i in 0..=5 {
        let x = x_max * i as f64 / 5.0;
        s.push_str(&format!(
            r#"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}" stroke="lightgray"/><text x="{0}" y="{3}" text-anchor="middle">{4}</text>
"#,
            sx(x),
            t,
            t + ph,
            t + ph + 15.0,
            num(x)
        ));
        let y = y_min + (y_max - y_min) * i as f64 / 5.0;
        s.push_str(&format!(
            r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}" stroke="lightgray"/><text x="{3}" y="{4}" text-anchor="end">{5:.3}</text>
"#,
            l,
            sy(y),
            l + pw,
            l - 5.0,
            sy(y) + 4.0,
            y
        ));
    }
    s.push_str(&format!(
        r#"<text x="{}" y="{}" text-anchor="middle">time (s)</text>
<text x="15" y="{}" text-anchor="middle" transform="rotate(-90 15 {})">{}</text>
"#,
        l + pw / 2.0,
        h - 5.0,
        t + ph / 2.0,
        t + ph / 2.0,
        esc(y_label)
    ));
    for (k, (label, colour, pts)) in series.iter().enumerate() {
        // thin the polyline to about 1000 points
        let stride = (pts.len() / 1000).max(1);
        let d: Vec<String> = pts
            .iter()
            .step_by(stride)
            .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
            .collect();
        s.push_str(&format!(
            r#"<polyline fill="none" stroke="{colour}" stroke-width="1.5" points="{}"/>
<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{colour}" stroke-width="2"/><text x="{}" y="{}">{}</text>
"#,
            d.join(" "),
            l + pw + 10.0,
            t + 10.0 + 18.0 * k as f64,
            l + pw + 30.0,
            t + 10.0 + 18.0 * k as f64,
            l + pw + 35.0,
            t + 14.0 + 18.0 * k as f64,
            esc(label)
        ));
    }
    s.push_str("</svg>\n");
    s
}

const COLOURS: [&str; 5] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#7f7f7f"];

fn plots() -> Result<(String, String), XtaskError> {
    let model = Model::prototype();
    // 1. The default experiment exactly as the FMU runs it with its start values: no input
    //    (h = 0, tau_ext = 0), at rest at home.
    let mut st = model.initial_state([0.0; 3], Vec3::zeros());
    let inputs = Inputs::zeros(model.n_tendons());
    let mut max_angle: f64 = 0.0;
    let steps = (modeldescription::DEFAULT_STOP_TIME / modeldescription::DEFAULT_STEP_SIZE).round()
        as usize;
    for _ in 0..steps {
        model
            .step(&mut st, modeldescription::DEFAULT_STEP_SIZE, &inputs)
            .map_err(XtaskError::DefaultExperiment)?;
        let o = model.outputs(&st, &inputs);
        for a in o.theta {
            max_angle = max_angle.max(a.abs());
        }
    }
    let rest = format!(
        "<p>With the start values (all h<sub>n</sub> = 0, no external torque, at rest at home) the default \
experiment stays at home: every tendon has zero stretch and carries nothing, and gravity acts along the \
link's axis. Largest |theta| over the 10 s, computed when this page was generated: {} rad.</p>\n",
        num(max_angle)
    );
    // 2. The default experiment's time span and step driven by the paper's open-loop sine.
    let sc = Scenario::paper_sine();
    let samples = run(&model, &sc, |_| {}).map_err(XtaskError::PaperSine)?;
    let deg = |x: f64| x.to_degrees();
    let ang: Vec<Series> = vec![
        (
            "theta1 reference",
            COLOURS[4],
            samples.iter().map(|s| (s.t, deg(s.theta_ref[0]))).collect(),
        ),
        (
            "theta1",
            COLOURS[0],
            samples.iter().map(|s| (s.t, deg(s.theta[0]))).collect(),
        ),
        (
            "theta2",
            COLOURS[1],
            samples.iter().map(|s| (s.t, deg(s.theta[1]))).collect(),
        ),
        (
            "theta3",
            COLOURS[2],
            samples.iter().map(|s| (s.t, deg(s.theta[2]))).collect(),
        ),
    ];
    let ten: Vec<Series> = (0..4)
        .map(|n| {
            let label: &'static str = ["t1", "t2", "t3", "t4"][n];
            (
                label,
                COLOURS[n],
                samples.iter().map(|s| (s.t, s.tensions[n])).collect(),
            )
        })
        .collect();
    let (amp, freq) = match sc.reference {
        Reference::Sine {
            amplitude,
            frequency,
            ..
        } => (amplitude.to_degrees(), frequency),
        Reference::Step { .. } => (0.0, 0.0),
    };
    let mut s = String::new();
    s.push_str(&format!(
        "<p>The same 10 s at 1 ms communication steps, with h<sub>1</sub>..h<sub>4</sub> from the library's \
open-loop command for theta1 = {} deg sin(2 pi {} Hz t) (inverse kinematics, eqs. 1-2, plus the minimum \
pretension t<sub>min</sub> = {} N of eqs. 9-10), held over each step, as an importer does. The Python \
tests feed the same signals (dist/paper_sine_inputs.csv) to the FMUs.</p>\n",
        num(amp),
        num(freq),
        num(sc.t_min)
    ));
    s.push_str(&svg_plot("Angles", "deg", &ang, sc.duration));
    s.push_str(&svg_plot("Tendon tensions", "N", &ten, sc.duration));
    Ok((rest, s))
}

pub(crate) fn variables_table() -> String {
    let t = table();
    let mut s = String::from(
        "<table>\n<tr><th>name</th><th>vr</th><th>causality</th><th>variability</th><th>type</th><th>unit</th>\
<th>display</th><th>min</th><th>max</th><th>start</th><th>description</th></tr>\n",
    );
    for v in t.variables() {
        let opt = |x: Option<f64>| x.map(num).unwrap_or_default();
        let start = match v.start {
            Some(Start::Real(x)) => num(x),
            Some(Start::Boolean(b)) => b.to_string(),
            Some(Start::String(x)) => format!("\"{}\"", esc(x)),
            None => String::new(),
        };
        s.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{:?}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(&v.name),
            v.value_reference,
            v.causality.as_str(),
            v.variability.as_str(),
            v.var_type,
            esc(v.unit().unwrap_or("")),
            esc(v.display_unit().unwrap_or("")),
            opt(v.min),
            opt(v.max),
            start,
            esc(&v.description)
        ));
    }
    s.push_str("</table>\n");
    s
}

fn layout_table(p: &Params) -> String {
    let l = &p.layout;
    let mut s = format!(
        "<p>Ball radius r = {} mm (a {} mm ball). Tendon n runs on the ball from its origin O<sub>n</sub> \
(socket, frame F) to its insertion I<sub>n</sub> (ball, frame M).</p>\n<table>\n<tr><th>tendon</th>\
<th>O<sub>n</sub> (mm, F)</th><th>I<sub>n</sub> (mm, M)</th><th>rest arc length L0<sub>n</sub> (mm)</th></tr>\n",
        num(l.radius() * 1e3),
        num(2.0 * l.radius() * 1e3)
    );
    let model = Model::new(p.clone()).ok();
    for n in 0..l.len() {
        let o = l.origins()[n] * 1e3;
        let i = l.insertions()[n] * 1e3;
        let l0 = model
            .as_ref()
            .map(|m| num(m.rest_lengths()[n] * 1e3))
            .unwrap_or_default();
        s.push_str(&format!(
            "<tr><td>{}</td><td>({}, {}, {})</td><td>({}, {}, {})</td><td>{}</td></tr>\n",
            n + 1,
            num(o.x),
            num(o.y),
            num(o.z),
            num(i.x),
            num(i.y),
            num(i.z),
            l0
        ));
    }
    s.push_str("</table>\n");
    let j = &p.inertia;
    s.push_str(&format!(
        "<p>EA = {} N, L_route = {} mm, J<sub>M</sub> = diag({}, {}, {}) kg.m<sup>2</sup> (off-diagonal {}, {}, {}), \
B = ({}, {}, {}) N.m.s/rad, m_link = {} kg at c = ({}, {}, {}) mm (M), g = ({}, {}, {}) m/s<sup>2</sup> (F), \
gyroscopic = {}, rtol = {}, atol = {}. The sources of these numbers are given in the project's README \
(section \"Default layout\" and the library's documentation of <code>Params::prototype</code>).</p>\n",
        num(p.ea),
        num(p.l_route * 1e3),
        num(j[(0, 0)]),
        num(j[(1, 1)]),
        num(j[(2, 2)]),
        num(j[(0, 1)]),
        num(j[(0, 2)]),
        num(j[(1, 2)]),
        num(p.damping.x),
        num(p.damping.y),
        num(p.damping.z),
        num(p.link_mass),
        num(p.com.x * 1e3),
        num(p.com.y * 1e3),
        num(p.com.z * 1e3),
        num(p.gravity.x),
        num(p.gravity.y),
        num(p.gravity.z),
        p.gyroscopic,
        num(p.tolerance.rtol),
        num(p.tolerance.atol)
    ));
    s
}

/// The whole page.
pub fn index_html() -> Result<String, XtaskError> {
    let t = table();
    let p = Params::prototype();
    let (rest, plot) = plots()?;
    let n_in = t
        .variables()
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .count();
    let n_out = t
        .variables()
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .count();
    let n_par = t
        .variables()
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
        .count();
    let units: Vec<String> = UNITS
        .iter()
        .map(|u| {
            let d: Vec<String> = u
                .display
                .iter()
                .map(|(n, f)| format!("{n} = {} {}", num(*f), u.name))
                .collect();
            if d.is_empty() {
                format!("<code>{}</code>", esc(u.name))
            } else {
                format!(
                    "<code>{}</code> (display: {})",
                    esc(u.name),
                    esc(&d.join(", "))
                )
            }
        })
        .collect();
    let cats: Vec<String> = LOG_CATEGORIES
        .iter()
        .map(|(n, d)| format!("<li><code>{n}</code>: {}</li>", esc(d)))
        .collect();
    Ok(format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>TendonJoint FMU</title>
<style>
body {{ font-family: sans-serif; max-width: 70em; margin: 2em auto; line-height: 1.4; }}
table {{ border-collapse: collapse; font-size: 90%; }} td, th {{ border: 1px solid #bbb; padding: 2px 6px; vertical-align: top; }}
code, pre {{ background: #f4f4f4; }} pre {{ padding: 0.5em; }}
</style></head><body>
<h1>TendonJoint: a tendon-driven 3-DOF spherical joint</h1>
<p>A ball in a socket, turned by {ntend} elastic tendons that run along the ball's surface: tendon (actuator)
positions in; angles, angular velocity, orientation, tensions and arc lengths out. The model follows the paper
"A tendon-driven spherical joint" (equation numbers below are the paper's) with the corrections of the project's
contract. Both FMUs hold <b>co-simulation</b> and <b>model exchange</b> in one binary:
<code>dist/2.0/TendonJoint.fmu</code> (FMI 2.0, binaries/linux64) and <code>dist/3.0/TendonJoint.fmu</code>
(FMI 3.0, binaries/x86_64-linux). guid / instantiationToken: <code>{token}</code> (a hash of the variable table).</p>
<p>{n_in} inputs, {n_out} outputs, {n_par} parameters. Capabilities: get/set and serialize FMU state; variable
communication step size; no directional derivatives; inputs are held constant over a communication step
(zero-order hold).</p>

<h2>Frames and angles</h2>
<ul>
<li>Fixed (proximal) frame F: origin at the ball centre; +x along the base cylinder's axis, from the base towards the
distal link; the x-y plane passes through the origin of tendon 1.</li>
<li>Moving (distal) frame M: fixed to the ball, equal to F at the home pose. R maps M to F.</li>
<li>Orientation state: unit quaternion q = (w, x, y, z), reported with w &gt;= 0; Euler angles are never integrated.</li>
<li>Angles (outputs, and initial values theta1_0..theta3_0): theta3 about x (roll), theta1 about y, theta2 about z,
all about <i>fixed</i> axes, applied x first: <code>R = Rz(theta2) Ry(theta1) Rx(theta3)</code>. rad in every
interface; deg is a display unit only.</li>
<li>omega: angular velocity of M relative to F, expressed in F.</li>
</ul>

<h2>Equations</h2>
<pre>
phi_n = acos(clamp(dot(R I_n, O_n) / r^2, -1, 1)),   L_n = r phi_n                     (eq. 1)
h_n   = L0_n - L_n   (inextensible tendon; L0_n = L_n at R = I; a pull is positive)     (eq. 2)
s_n   = h_n - (L0_n - L_n(R))        stretch; tendon n is slack when s_n &lt; 0
t_n   = k_n max(0, s_n),   k_n = EA / (L_route + L0_n - h_n)
tau_n = r t_n u_n,   u_n = (R I_n x O_n) / |R I_n x O_n|                              (eq. 3, normalised)
tau   = sum_n tau_n = A(R) t,   A = [r u_1 ... r u_N]                                  (eqs. 4-6)
J_F domega/dt = A t - B omega + tau_ext + (R c) x (m g) - gamma omega x (J_F omega)   (eq. 7, generalised)
J_F = R J_M R^T,   dq/dt = 0.5 (0, omega) * q
force closure at a pose: tensions t &gt; 0 with A t = 0 and rank A = 3                   (eq. 8)
singularity_margin = min_n sin(phi_n)                                                  (section II.B)
</pre>
<p>The paper prints eq. 3 as <code>t_n (R I_n x O_n) / r</code>, whose magnitude is r t_n sin(phi_n); that
contradicts its Appendix II and its Jacobian (eqs. 4-6). The normalised form above is the one consistent with
virtual work. gamma = 1 when the parameter <code>gyroscopic</code> is true (the default); gamma = 0 is the paper's
simplification.</p>
<p>Co-simulation: fmi2DoStep / fmi3DoStep integrate these equations with the library's adaptive integrator to the
tolerances <code>rtol</code> and <code>atol</code> (an importer's tolerance, given to fmi2SetupExperiment or
fmi3EnterInitializationMode, replaces rtol); any communication step works, and how a run is cut into steps changes
the result only within the tolerance. Model exchange: 7 continuous states <code>x_q_w, x_q_x, x_q_y, x_q_z,
omega_x, omega_y, omega_z</code> (the quaternion as integrated; the outputs q_* are its normalised, w &gt;= 0 form),
their derivatives <code>der(...)</code>, and 4 event indicators, the stretches <code>s1..s4</code>, which change
sign when a tendon goes slack or taut (the right-hand side is continuous there but not smooth; no discrete state
changes at these events).</p>

<h2>Default layout and parameters (the prototype)</h2>
{layout}

<h2>Default experiment</h2>
<p>0 to 10 s, step 1e-3 s.</p>
{rest}
{plot}

<h2>Variables</h2>
<p>Units: {units}.</p>
{vars}

<h2>Errors, logging and FMU state</h2>
<ul>
<li>Bad values fail loudly and are never clamped: a NaN or infinite value, or one outside its min/max, is refused
by the setter with an error that names the variable; an actuator position that leaves no free tendon length is
refused naming the input. A parameter the library refuses (e.g. a layout point off the sphere, a singular or
non-force-closed layout, EA &lt;= 0) fails at exitInitializationMode with a message naming the parameter.</li>
<li>A call in the wrong state (e.g. doStep before initialization, setting a fixed parameter after it) returns an
error and logs why. Null pointers and wrong array lengths are errors. No panic crosses the FFI boundary: a caught
panic returns Fatal and leaves the instance usable only for free.</li>
<li>Log categories:<ul>{cats}</ul>
loggingOn at instantiation switches all categories on. fmi2SetDebugLogging / fmi3SetDebugLogging with named
categories switch exactly those; with no categories, loggingOn = true switches all on and false switches the debug
categories (logEvents, logCalls) off, while errors and warnings still reach the importer's logger.</li>
<li>FMU state (get/set, serialize/deserialize): a portable, versioned little-endian format: magic
<code>TJFMUST\0</code>, format version, payload length, payload (model token hash, FMI version, interface, mode,
every parameter and input, the integrator state including its step-size memory, the model-exchange states, times,
tolerance), FNV-1a 64 checksum. A corrupted, truncated or foreign buffer is refused and never read as state;
restoring continues bit for bit.</li>
</ul>
<p>Value reference blocks: inputs {vr_h}.., outputs {vr_theta}.., model-exchange locals {vr_sq}.., parameters {vr_r}...</p>
</body></html>
"#,
        ntend = modeldescription::N_TENDONS,
        token = esc(t.token()),
        layout = layout_table(&p),
        rest = rest,
        plot = plot,
        units = units.join(", "),
        vars = variables_table(),
        cats = cats.join(""),
        vr_h = vr::H,
        vr_theta = vr::THETA,
        vr_sq = vr::STATE_Q,
        vr_r = vr::R,
    ))
}
