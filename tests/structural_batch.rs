//! Structural arms in one rapier world (`RapierBatch`): every arm, with its rotors, segments,
//! pendulum or wall, ends bit-identical to the same arm alone, even with every arm's tool and wall
//! at the same place (the walls meet only their own arm's tool) and arms leaving and joining.

use armlab::arm::{Arm, VecN};
use armlab::plant::{
    ArmSpec, Contact, Coupling, Drive, FlexibleLinks, Hidden, Measure, Payload, Pendulum, Plant,
    PlantView, RapierArm, RapierBatch, RapierSettings, Structure, WorldKey,
};
use nalgebra::Vector2;

/// Every number an arm reports, hidden states included, as bits.
fn bits(p: &dyn PlantView<2>) -> Vec<u64> {
    let (q, qd, x, xd) = (p.q(), p.qd(), p.ee_position(), p.ee_velocity());
    let (qs, qds) = p.sensed_state();
    let h: Hidden<2> = p.hidden();
    q.iter()
        .chain(qd.iter())
        .chain(x.iter())
        .chain(xd.iter())
        .chain(qs.iter())
        .chain(qds.iter())
        .chain(h.rotor_rad.iter())
        .chain(h.rotor_radps.iter())
        .chain(h.deflection_rad.iter())
        .chain(h.pendulum.iter())
        .chain(h.contact_force_n.iter())
        .chain(h.contact_point_m.iter())
        .chain([h.penetration_m, p.time_s()].iter())
        .chain(h.segments().iter())
        .chain(h.bend_m.iter())
        .map(|v| v.to_bits())
        .collect()
}

/// The structure of arm `i`: each effect alone, then pairs of them, then a rigid arm.
fn structure(i: usize) -> Structure<2> {
    let spring = Drive {
        rotor_inertia_kgm2: [2e-4; 2],
        gear_ratio: [50.0; 2],
        gear_inertia_kgm2: [1e-2; 2],
        coupling: Coupling::Spring {
            stiffness_nm_per_rad: [300.0, 200.0],
            damping_nms: [1.0; 2],
        },
        measure: if i.is_multiple_of(2) {
            Measure::Rotor
        } else {
            Measure::Link
        },
    };
    let backlash = Drive {
        coupling: Coupling::Backlash {
            half_gap_rad: [0.02; 2],
        },
        ..spring
    };
    let pendulum = Pendulum {
        mass_kg: 0.4,
        length_m: 0.3,
        damping_nms: 0.01,
        start_rad: 0.2,
    };
    // Every contact arm's wall is the same floor, under every arm's tool.
    let contact = Contact {
        wall_point_m: [1.0, 0.9],
        wall_normal: [0.0, 1.0],
        wall_half_length_m: 3.0,
        wall_thickness_m: 0.1,
        tool_radius_m: 0.03,
        friction: 0.4,
    };
    let flex = FlexibleLinks {
        segments: 3,
        bending_stiffness_nm2: [80.0; 2],
        damping_nms: [0.05; 2],
    };
    let mut s = Structure::default();
    match i % 9 {
        0 => s.drive = Some(spring),
        1 => s.drive = Some(backlash),
        2 => s.pendulum = Some(pendulum),
        3 => s.contact = Some(contact),
        4 => s.flexible_links = Some(flex),
        5 => s.armature_kgm2 = Some([0.4, 0.2]),
        6 => {
            s.drive = Some(spring);
            s.contact = Some(contact);
        }
        7 => {
            s.flexible_links = Some(flex);
            s.pendulum = Some(pendulum);
        }
        _ => {}
    }
    s
}

fn spec(i: usize) -> ArmSpec<2> {
    // Flexible links need uniform rods; the others keep the paper's point masses.
    let arm = if structure(i).flexible_links.is_some() {
        Arm::uniform_rods([1.0, 1.0], [0.8, 2.4], 9.81)
    } else {
        armlab::arm::paper_arm()
    };
    let mut s = ArmSpec::new(
        arm,
        VecN::<2>::new(-0.3 + 0.05 * i as f64, 1.0 + 0.05 * i as f64),
    );
    s.structure = structure(i);
    if i % 4 == 1 {
        s.limits = [Some([-1.5, 1.5]), Some([0.2, 2.0])];
    }
    s
}

fn drive(p: &mut dyn PlantView<2>, i: usize, k: usize) {
    let t = k as f64 * 1e-3;
    let w = 1.0 + 0.2 * i as f64;
    // Gravity hold of the paper's arm plus a swing: the contact arms press into their floor.
    p.set_torque(&VecN::<2>::new(
        30.0 + 10.0 * (w * t).sin(),
        10.0 + 5.0 * (2.0 * w * t).cos(),
    ));
    match (k + 131 * i) % 900 {
        200 => p.set_payloads(&[Payload {
            link: 1,
            mass_kg: 0.2,
            at_m: [0.8, 0.0],
        }]),
        450 => p.set_external_force(Vector2::new(3.0, -2.0)),
        500 => p.set_external_force(Vector2::zeros()),
        700 => p.set_payloads(&[]),
        _ => {}
    }
}

#[test]
fn structural_arms_in_one_world_are_bit_identical_to_each_alone() {
    let settings = RapierSettings::default();
    let key = WorldKey::new(settings, 1e-3, 9.81);
    let n = 18;
    let mut batch = RapierBatch::<2>::new(key);
    let mut ids: Vec<_> = (0..n).map(|i| Some(batch.insert(spec(i)))).collect();
    let mut alone: Vec<RapierArm<2>> = (0..n).map(|i| RapierArm::new(spec(i), settings)).collect();
    let steps = 3000;
    let (mut contacts, mut checked) = (0, 0);
    for k in 0..steps {
        for i in 0..n {
            if let Some(id) = ids[i] {
                drive(&mut batch.arm(id).unwrap(), i, k);
                drive(&mut alone[i], i, k);
            }
        }
        batch.step();
        for (i, a) in alone.iter_mut().enumerate() {
            if ids[i].is_some() {
                a.step(1e-3);
            }
        }
        // Arm 5 leaves half-way, and its slot is taken by a new arm 5 that starts over.
        if k == steps / 2 {
            batch.remove(ids[5].take().unwrap()).unwrap();
            ids[5] = Some(batch.insert(spec(5)));
            alone[5] = RapierArm::new(spec(5), settings);
        }
        if k % 100 == 99 {
            for i in 0..n {
                let id = ids[i].unwrap();
                assert_eq!(
                    bits(&batch.arm(id).unwrap()),
                    bits(&alone[i]),
                    "arm {i} ({:?}) at step {k}",
                    spec(i).structure.effect_names()
                );
                checked += 1;
                contacts += usize::from(alone[i].hidden().in_contact);
            }
        }
    }
    println!("{checked} comparisons, {contacts} of them in contact");
    // The test must see the walls at work, or it proves nothing about them.
    assert!(contacts > 20, "only {contacts} comparisons in contact");
}
