//! The generated description against the model it describes: loaded back by the URDF reader,
//! it has the same dynamics (mass matrix, inverse dynamics) and the same links in the same
//! places at random states; a URDF model's links are its file's.

use std::path::Path;

use tellegen_dynamics::load::{builtin, urdf::from_str};
use tellegen_dynamics::sample::{random_state, random_tree};
use tellegen_dynamics::{
    Data, Model, Validation, forward_kinematics, frame_placement, inverse_dynamics, load_model,
    mass_matrix,
};
use tellegen_ros2::frames::{Links, urdf};
use tellegen_ros2::msg::{TfMessage, Time};

fn models() -> Vec<Model> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let mut models = vec![builtin("paper-arm", Validation::default()).unwrap()];
    for file in ["puma560.toml", "scara.toml"] {
        models.push(load_model(&dir.join(file), Validation::default()).unwrap());
    }
    // trees with prismatic joints and skewed axes
    models.extend((0..4).map(|seed| random_tree(7, 0.3, seed)));
    models
}

#[test]
fn the_generated_description_loads_back_to_the_same_arm() {
    for model in models() {
        let text = urdf(&model);
        let loaded = from_str(&text, "generated", Validation::default())
            .unwrap_or_else(|e| panic!("{}: {e}\n{text}", model.name));
        let n = model.nv();
        assert_eq!(loaded.nv(), n, "{}", model.name);
        let (ours, theirs) = (Links::of(&model), Links::of(&loaded));
        let names = |l: &Links| l.links.iter().map(|l| l.name.clone()).collect::<Vec<_>>();
        assert_eq!(ours.root, theirs.root);
        let mut sorted = names(&theirs);
        sorted.sort();
        let mut expected = names(&ours);
        expected.sort();
        assert_eq!(sorted, expected, "{}", model.name);
        let (mut d, mut e) = (Data::new(&model), Data::new(&loaded));
        for seed in 0..5 {
            let (q, qd, qdd) = random_state(n, seed);
            let m1 = mass_matrix(&model, &mut d, &q).unwrap().clone();
            let m2 = mass_matrix(&loaded, &mut e, &q).unwrap().clone();
            assert!((&m1 - &m2).amax() < 1e-9, "{}: M differs", model.name);
            let t1 = inverse_dynamics(&model, &mut d, &q, &qd, &qdd, None)
                .unwrap()
                .clone();
            let t2 = inverse_dynamics(&loaded, &mut e, &q, &qd, &qdd, None)
                .unwrap()
                .clone();
            assert!((&t1 - &t2).amax() < 1e-9, "{}: tau differs", model.name);
            forward_kinematics(&model, &mut d, &q).unwrap();
            forward_kinematics(&loaded, &mut e, &q).unwrap();
            for link in &ours.links {
                let there = theirs.links.iter().find(|l| l.name == link.name).unwrap();
                let a = frame_placement(&model, &d, link.frame).unwrap();
                let b = frame_placement(&loaded, &e, there.frame).unwrap();
                assert!(
                    (a.translation.vector - b.translation.vector).norm() < 1e-9
                        && a.rotation.angle_to(&b.rotation) < 1e-9,
                    "{}: link {} at {a} and {b}",
                    model.name,
                    link.name
                );
            }
        }
    }
}

#[test]
fn a_urdf_models_links_are_its_files_placed_by_forward_kinematics() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/panda.urdf");
    let model = load_model(&path, Validation::default()).unwrap();
    let links = Links::of(&model);
    assert_eq!(links.root, "panda_link0");
    let names: Vec<&str> = links.links.iter().map(|l| l.name.as_str()).collect();
    for link in [
        "panda_link1",
        "panda_link7",
        "panda_hand",
        "panda_leftfinger",
    ] {
        assert!(names.contains(&link), "{names:?}");
    }
    assert!(!names.contains(&"panda_link0"));
    // every link moves with a joint but none (the hand is fixed to link 8, which is fixed to 7)
    let fixed = links.fixed(&model, Time::default());
    assert!(fixed.transforms.is_empty(), "{fixed:?}");
    let mut data = Data::new(&model);
    let (q, ..) = random_state(model.nv(), 3);
    forward_kinematics(&model, &mut data, &q).unwrap();
    let mut tf = TfMessage::default();
    let stamp = Time { sec: 5, nanosec: 7 };
    links.moving_into(&model, &data, stamp, &mut tf);
    assert_eq!(tf.transforms.len(), links.links.len());
    let hand = tf
        .transforms
        .iter()
        .find(|t| t.child_frame_id == "panda_hand")
        .unwrap();
    assert_eq!(hand.header.frame_id, "panda_link0");
    assert_eq!(hand.header.stamp, stamp);
    let k = model.frame("panda_hand").unwrap();
    let pose = frame_placement(&model, &data, k).unwrap();
    assert!((hand.transform.translation.z - pose.translation.vector.z).abs() < 1e-12);
    // the next update writes in place
    links.moving_into(&model, &data, Time::default(), &mut tf);
    assert_eq!(tf.transforms.len(), links.links.len());
}
