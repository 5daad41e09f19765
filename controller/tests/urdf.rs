//! The URDF loader: the bundled Panda written as URDF and read back is the same model; joints about other
//! axes against an independent forward kinematics and the potential energy; fixed links merged; every error
//! names what is wrong and where.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use rand::{RngExt, SeedableRng};
use tspvc_controller::model::urdf::{description_from_urdf, to_urdf, UrdfOptions};
use tspvc_controller::model::*;

fn from_urdf(text: &str) -> Result<Model, ModelError> {
    let d = description_from_urdf(text, "test.urdf", &UrdfOptions::default())?;
    Model::from_description(d, "test.urdf")
}

fn random_states(n: usize, seed: u64) -> Vec<(Vector7, Vector7, Vector7)> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let lim = Model::panda().limits;
    (0..n)
        .map(|_| {
            let q = Vector7::from_fn(|i, _| rng.random_range(lim.q_min[i]..lim.q_max[i]));
            let qd = Vector7::from_fn(|_, _| rng.random_range(-2.0..2.0));
            let qdd = Vector7::from_fn(|_, _| rng.random_range(-5.0..5.0));
            (q, qd, qdd)
        })
        .collect()
}

fn max_diff<const R: usize, const C: usize>(
    a: &nalgebra::SMatrix<f64, R, C>,
    b: &nalgebra::SMatrix<f64, R, C>,
) -> f64 {
    (a - b).abs().max()
}

#[test]
fn the_panda_written_as_urdf_and_read_back_is_the_same_model() {
    let dh = Model::panda();
    let text = to_urdf(&dh);
    let u = from_urdf(&text).unwrap();
    // The URDF has no TCP (a frame, not a link): give the read model the DH model's.
    let u = u.with_tcp_offset(dh.description.tcp_offset).unwrap();
    assert_eq!(u.joint_names(), dh.joint_names());
    let (la, lb) = (&dh.limits, &u.limits);
    assert_eq!(
        (la.q_min, la.q_max, la.qd_max, la.tau_min, la.tau_max),
        (lb.q_min, lb.q_max, lb.qd_max, lb.tau_min, lb.tau_max)
    );
    let (mut a, mut b) = (Data::new(), Data::new());
    for (q, qd, qdd) in random_states(100, 7) {
        let (ta, tb) = (
            forward_kinematics(&dh, &mut a, &q),
            forward_kinematics(&u, &mut b, &q),
        );
        assert!(max_diff(&ta.r, &tb.r) < 1e-12 && max_diff(&ta.p, &tb.p) < 1e-12);
        for i in 0..NJ {
            assert!(max_diff(&a.o_m[i].r, &b.o_m[i].r) < 1e-12, "frame {i}");
            assert!(max_diff(&a.o_m[i].p, &b.o_m[i].p) < 1e-12, "frame {i}");
        }
        let (ja, jb) = (tcp_jacobian(&dh, &mut a, &q), tcp_jacobian(&u, &mut b, &q));
        assert!(max_diff(&ja, &jb) < 1e-12);
        let (ra, rb) = (
            rnea(&dh, &mut a, &q, &qd, &qdd),
            rnea(&u, &mut b, &q, &qd, &qdd),
        );
        assert!(max_diff(&ra, &rb) < 1e-10, "rnea {}", max_diff(&ra, &rb));
        let (ma, mb) = (crba(&dh, &mut a, &q), crba(&u, &mut b, &q));
        assert!(max_diff(&ma, &mb) < 1e-12, "crba {}", max_diff(&ma, &mb));
        let (ga, gb) = (gravity(&dh, &mut a, &q), gravity(&u, &mut b, &q));
        assert!(max_diff(&ga, &gb) < 1e-11);
    }
}

/// Seven joints about the given axes, each placed by `origins[i]` (xyz, rpy) in the previous link, with one
/// inertial per link (offset and turned by its origin), limits, and a hand fixed to the last link.
fn chain(axes: &[[f64; 3]; 7], hand: bool) -> String {
    let mut s = String::from("<robot name=\"test arm\">\n<link name=\"base\"/>\n");
    for (i, &[x, y, z]) in axes.iter().enumerate() {
        let f = i as f64;
        s += &format!(
            "<link name=\"l{i}\"><inertial><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><mass value=\"{}\"/>\
             <inertia ixx=\"{}\" ixy=\"0.001\" ixz=\"-0.002\" iyy=\"{}\" iyz=\"0.0005\" izz=\"{}\"/></inertial></link>\n",
            0.01 * f,
            -0.02,
            0.05 + 0.01 * f,
            0.1 * f,
            -0.2,
            0.3,
            2.0 - 0.2 * f,
            0.02 + 0.001 * f,
            0.03,
            0.025
        );
        let parent = if i == 0 {
            "base".to_string()
        } else {
            format!("l{}", i - 1)
        };
        s += &format!(
            "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><axis xyz=\"{x} {y} {z}\"/>\
             <limit lower=\"-2.5\" upper=\"2.5\" velocity=\"2\" effort=\"80\"/></joint>\n",
            0.02 * f,
            0.01,
            0.15,
            if i % 2 == 0 { std::f64::consts::FRAC_PI_2 } else { 0.3 },
            0.1 * f,
            -0.2
        );
    }
    if hand {
        s += "<link name=\"hand\"><inertial><origin xyz=\"0 0 0.04\"/><mass value=\"0.7\"/>\
              <inertia ixx=\"0.002\" ixy=\"0\" ixz=\"0\" iyy=\"0.002\" iyz=\"0\" izz=\"0.001\"/></inertial></link>\n\
              <joint name=\"hand_joint\" type=\"fixed\"><parent link=\"l6\"/><child link=\"hand\"/>\
              <origin xyz=\"0 0 0.1\" rpy=\"0 0 -0.785\"/></joint>\n";
    }
    s + "</robot>\n"
}

const AXES: [[f64; 3]; 7] = [
    [0.0, 0.0, 1.0],
    [1.0, 0.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, -1.0],
    [0.6, 0.0, 0.8],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
];

fn rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
    *(Rotation3::from_axis_angle(&Vector3::z_axis(), y)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), r))
    .matrix()
}

#[test]
fn joints_about_any_axis_follow_the_urdf_conventions() {
    let m = from_urdf(&chain(&AXES, false)).unwrap();
    let mut d = Data::new();
    for (q, _, _) in random_states(50, 3) {
        forward_kinematics(&m, &mut d, &q);
        // Independently: T = Π origin_i · Rot(axis_i, q_i), nalgebra's rotations.
        let (mut r, mut p) = (Matrix3::identity(), Vector3::zeros());
        for i in 0..7 {
            let f = i as f64;
            p += r * Vector3::new(0.02 * f, 0.01, 0.15);
            let roll = if i % 2 == 0 {
                std::f64::consts::FRAC_PI_2
            } else {
                0.3
            };
            r *= rpy(roll, 0.1 * f, -0.2);
            let axis = Unit::new_normalize(Vector3::from(AXES[i]));
            r *= Rotation3::from_axis_angle(&axis, q[i]).matrix();
            // The model's joint frame turns z onto the axis: its z column is the axis in the base frame.
            let z = d.o_m[i].r.column(2).into_owned();
            assert!((z - r * axis.into_inner()).norm() < 1e-12, "joint {i} axis");
            assert!((d.o_m[i].p - p).norm() < 1e-12, "joint {i} origin");
        }
        // No flange offset in this file: the flange is the last link's frame.
        assert!((d.flange.p - p).norm() < 1e-12);
        assert!(max_diff(&d.flange.r, &r) < 1e-12);
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential_energy_whatever_the_axes() {
    let m = from_urdf(&chain(&AXES, true)).unwrap();
    let mut d = Data::new();
    for (q, _, _) in random_states(20, 5) {
        let g = gravity(&m, &mut d, &q);
        for i in 0..7 {
            let h = 1e-6;
            let (mut a, mut b) = (q, q);
            a[i] += h;
            b[i] -= h;
            let dv =
                (potential_energy(&m, &mut d, &a) - potential_energy(&m, &mut d, &b)) / (2.0 * h);
            assert!((g[i] - dv).abs() < 1e-6, "joint {i}: {} vs {dv}", g[i]);
        }
    }
}

#[test]
fn a_link_fixed_to_the_last_one_is_merged_into_it() {
    let bare = from_urdf(&chain(&AXES, false)).unwrap();
    let with = from_urdf(&chain(&AXES, true)).unwrap();
    assert!((with.links[6].mass - bare.links[6].mass - 0.7).abs() < 1e-12);
    // The same hand as the model's payload on the flange of the bare arm (the flange is the last link
    // there): the same dynamics.
    let hand_frame_r = rpy(0.0, 0.0, -0.785);
    let com = Vector3::new(0.0, 0.0, 0.1) + hand_frame_r * Vector3::new(0.0, 0.0, 0.04);
    let inertia = hand_frame_r
        * Matrix3::from_diagonal(&Vector3::new(0.002, 0.002, 0.001))
        * hand_frame_r.transpose();
    let load = PayloadDescription {
        mass: 0.7,
        com: com.into(),
        inertia: InertiaEntries::from_matrix(&inertia),
    };
    let loaded = bare.with_payload(Some(load)).unwrap();
    let (mut a, mut b) = (Data::new(), Data::new());
    for (q, qd, qdd) in random_states(20, 11) {
        let (ra, rb) = (
            rnea(&with, &mut a, &q, &qd, &qdd),
            rnea(&loaded, &mut b, &q, &qd, &qdd),
        );
        assert!(max_diff(&ra, &rb) < 1e-10, "{}", max_diff(&ra, &rb));
    }
    // With the hand, the chain ends at the hand's frame (it does not branch).
    let mut d = Data::new();
    let q = Vector7::zeros();
    forward_kinematics(&with, &mut d, &q);
    // The URDF's link frame is the joint frame turned back off its axis.
    let link6 = Pose {
        r: d.o_m[6].r * with.axis_frames[6].transpose(),
        p: d.o_m[6].p,
    };
    let hand = link6.compose(&Pose {
        r: hand_frame_r,
        p: Vector3::new(0.0, 0.0, 0.1),
    });
    assert!((d.flange.p - hand.p).norm() < 1e-12 && max_diff(&d.flange.r, &hand.r) < 1e-12);
}

fn error_of(text: &str, opts: &UrdfOptions) -> String {
    match description_from_urdf(text, "arm.urdf", opts)
        .and_then(|d| Model::from_description(d, "arm.urdf"))
    {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_loader_error_names_what_is_wrong_and_where() {
    let good = chain(&AXES, true);
    let none = UrdfOptions::default();
    // The good chain with `from` replaced by `to`, loaded without options.
    let edited = |from: &str, to: &str, needles: &'static [&'static str]| {
        (good.replace(from, to), none.clone(), needles)
    };
    let cases: Vec<(String, UrdfOptions, &[&str])> = vec![
        ("<robot name=\"x\"><link".into(), none.clone(), &["arm.urdf", "not a readable URDF"]),
        edited("name=\"j3\" type=\"revolute\"", "name=\"j3\" type=\"prismatic\"", &["joint j3 (line", "prismatic", "only revolute, continuous and fixed"]),
        edited("<limit lower=\"-2.5\" upper=\"2.5\" velocity=\"2\" effort=\"80\"/></joint>\n<link name=\"l5\"", "</joint>\n<link name=\"l5\"", &["joint j4", "<limit>"]),
        edited("</robot>", "<link name=\"other\"/><joint name=\"extra\" type=\"revolute\"><parent link=\"l2\"/><child link=\"other\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" velocity=\"1\" effort=\"1\"/></joint></robot>", &["link l2 (line", "branches", "--tip-link"]),
        (
            good.replace("<joint name=\"j6\"", "<joint name=\"j6x\" type=\"fixed\"><parent link=\"l5\"/><child link=\"l6x\"/></joint><link name=\"l6x\"/><joint name=\"j6\"")
                .replace("<parent link=\"l5\"/><child link=\"l6\"/>", "<parent link=\"l6x\"/><child link=\"l6\"/>"),
            none.clone(),
            &[],
        ),
        (good.clone(), UrdfOptions { tip_link: Some("nowhere".into()), ..Default::default() }, &["tip_link", "no link nowhere"]),
        (good.clone(), UrdfOptions { tip_link: Some("l4".into()), ..Default::default() }, &["has 5 moving joints", "takes 7"]),
        edited("<inertia ixx=\"0.002\" ixy=\"0\"", "<inertia ixx=\"-0.002\" ixy=\"0\"", &["link hand (line", "inertial", "positive semi-definite"]),
        edited("<joint name=\"j2\" type=\"revolute\">", "<joint name=\"j2\" type=\"revolute\"><mimic joint=\"j1\"/>", &["joint j2", "mimic"]),
        edited("<axis xyz=\"0 -1 0\"/>", "<axis xyz=\"0 0 0\"/>", &["joint j2", "axis"]),
        edited("</robot>", "<link name=\"l3\"/></robot>", &["link l3 (line", "defined twice"]),
        (
            good.replacen("lower=\"-2.5\" upper=\"2.5\"", "", 1),
            none.clone(),
            &["joint j0 (line", "lower 0 is not below upper 0"],
        ),
    ];
    for (k, (text, opts, needles)) in cases.iter().enumerate() {
        if needles.is_empty() {
            // A fixed joint inside the chain is folded into the next placement: accepted.
            let d = description_from_urdf(text, "arm.urdf", opts).unwrap();
            Model::from_description(d, "arm.urdf").unwrap();
            continue;
        }
        let e = error_of(text, opts);
        for n in *needles {
            assert!(e.contains(n), "case {k}: {e:?} lacks {n:?}");
        }
    }
}

#[test]
fn the_tcp_can_be_a_frame_fixed_to_the_last_link() {
    // A TCP frame 0.1 m beyond the hand along its z axis, turned about it, and a second link on the hand
    // (so the chain branches there and the flange stays the hand).
    let text = chain(&AXES, true).replace(
        "</robot>",
        "<link name=\"tcp\"/><joint name=\"tcp_joint\" type=\"fixed\"><parent link=\"hand\"/><child link=\"tcp\"/>\
         <origin xyz=\"0 0 0.1\" rpy=\"0 0 0.3\"/></joint>\
         <link name=\"camera\"/><joint name=\"camera_joint\" type=\"fixed\"><parent link=\"hand\"/><child link=\"camera\"/>\
         <origin xyz=\"0.05 0 0\"/></joint></robot>",
    );
    let opts = UrdfOptions {
        tcp_frame: Some("tcp".into()),
        ..Default::default()
    };
    let m = Model::from_urdf_str(&text, "t.urdf", &opts).unwrap();
    let t = m.tcp_in_flange();
    assert!(
        (t.p - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-12,
        "{:?}",
        t.p
    );
    assert!(max_diff(&t.r, &rpy(0.0, 0.0, 0.3)) < 1e-12);
    let opts = UrdfOptions {
        tcp_frame: Some("l3".into()),
        ..Default::default()
    };
    let e = Model::from_urdf_str(&text, "t.urdf", &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tcp_frame") && e.contains("l3") && e.contains("not a link fixed"),
        "{e}"
    );
}

#[test]
fn an_overlay_adds_what_the_urdf_lacks_and_names_what_it_does_not_know() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("urdf_overlay");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("arm.urdf"), chain(&AXES, true)).unwrap();
    let overlay = "urdf = \"arm.urdf\"\nname = \"my arm\"\ntcp_offset = 0.05\nready = [0, 0.1, 0, 0.2, 0, 0.3, 0]\n\
                   [[joint]]\nname = \"j3\"\nqdd_max = 12.0\ndtau_max = 900.0\nqd_max = 1.5\n";
    std::fs::write(dir.join("arm.toml"), overlay).unwrap();
    let m = tspvc_controller::files::read_model(dir.join("arm.toml")).unwrap();
    assert_eq!(m.name, "my arm");
    assert_eq!(
        (
            m.limits.qdd_max[3],
            m.limits.dtau_max[3],
            m.limits.qd_max[3]
        ),
        (12.0, 900.0, 1.5)
    );
    assert!(m.limits.qdd_max[2].is_infinite());
    assert_eq!(m.ready[3], 0.2);
    assert_eq!(m.description.tcp_offset, 0.05);
    std::fs::write(
        dir.join("bad.toml"),
        "urdf = \"arm.urdf\"\n[[joint]]\nname = \"j9\"\nqdd_max = 1.0\n",
    )
    .unwrap();
    let e = tspvc_controller::files::read_model(dir.join("bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml") && e.contains("joint j9") && e.contains("j0, j1"),
        "{e}"
    );
    std::fs::write(dir.join("missing.toml"), "urdf = \"nowhere.urdf\"\n").unwrap();
    let e = tspvc_controller::files::read_model(dir.join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nowhere.urdf"), "{e}");
}

/// One random edit of a URDF text: a character deleted, duplicated or replaced, a number replaced by an
/// extreme one, a tag's name changed, or a span cut out.
fn mutate(text: &str, rng: &mut rand::rngs::StdRng) -> String {
    let b: Vec<char> = text.chars().collect();
    let at = rng.random_range(0..b.len());
    let mut out: Vec<char> = b.clone();
    match rng.random_range(0..6) {
        0 => {
            out.remove(at);
        }
        1 => out.insert(at, b[at]),
        2 => out[at] = ['<', '>', '"', '/', '=', ' ', '0', '-', 'e', '.'][rng.random_range(0..10)],
        3 => {
            let s: String = b.iter().collect();
            let nums = [
                "NaN", "inf", "-inf", "1e308", "-1e308", "0", "-0", "1e-320", "", "x",
            ];
            let digits: Vec<usize> = s
                .match_indices(|c: char| c.is_ascii_digit())
                .map(|(i, _)| i)
                .collect();
            if let Some(&i) = digits.get(rng.random_range(0..digits.len().max(1))) {
                let j = s[i..].find([' ', '"']).map_or(s.len(), |k| i + k);
                return format!(
                    "{}{}{}",
                    &s[..i],
                    nums[rng.random_range(0..nums.len())],
                    &s[j..]
                );
            }
        }
        4 => {
            let s: String = b.iter().collect();
            let swaps = [
                ("revolute", "prismatic"),
                ("revolute", "continuous"),
                ("fixed", "floating"),
                ("<inertial>", ""),
                ("<limit ", "<limot "),
                ("parent link=\"l2\"", "parent link=\"l5\""),
                ("child link=\"l3\"", "child link=\"l1\""),
                ("name=\"l4\"", "name=\"l3\""),
            ];
            let (a, z) = swaps[rng.random_range(0..swaps.len())];
            return s.replacen(a, z, 1);
        }
        _ => {
            let len = rng.random_range(1..200).min(b.len() - at);
            out.drain(at..at + len);
        }
    }
    out.into_iter().collect()
}

#[test]
fn thousands_of_mutated_urdfs_give_errors_or_models_never_a_panic() {
    let base = [chain(&AXES, true), to_urdf(&Model::panda())];
    let mut rng = rand::rngs::StdRng::seed_from_u64(2026);
    let (mut ok, mut refused) = (0, 0);
    for k in 0..3000 {
        let mut text = base[k % 2].clone();
        for _ in 0..rng.random_range(1..4) {
            text = mutate(&text, &mut rng);
        }
        match description_from_urdf(&text, "fuzz.urdf", &UrdfOptions::default())
            .and_then(|d| Model::from_description(d, "fuzz.urdf"))
        {
            Ok(m) => {
                // A model that loads is usable: finite dynamics at its ready pose.
                let mut d = Data::new();
                let g = gravity(&m, &mut d, &m.ready);
                assert!(g.iter().all(|v| v.is_finite()), "case {k}: {g:?}");
                ok += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("fuzz.urdf"), "case {k}: {e}");
                refused += 1;
            }
        }
    }
    // Both outcomes occur: the mutations are neither all harmless nor all fatal.
    assert!(ok > 100 && refused > 1000, "{ok} loaded, {refused} refused");
}
