//! Training, determinism, chunking, checkpoints and resume on a tiny synthetic split.

use camera::{Intrinsics, Pose};
use nerf::{checkpoint, ModelConfig, NerfConfig, Trainer};

/// Four 8x8 views around the origin of images with a colour gradient.
fn split() -> scene::Split {
    let k = Intrinsics::from_focal(8.0, 8, 8).unwrap();
    let poses: Vec<Pose> = (0..4)
        .map(|i| {
            let a = i as f32 * 1.3;
            Pose::look_at(
                [4.0 * a.cos(), 4.0 * a.sin(), 1.5],
                [0.0; 3],
                [0.0, 0.0, 1.0],
            )
            .unwrap()
        })
        .collect();
    let mut images = Vec::new();
    for v in 0..4 {
        for p in 0..64 {
            let (u, w) = ((p % 8) as f32 / 8.0, (p / 8) as f32 / 8.0);
            images.extend([u, w, 0.25 * v as f32]);
        }
    }
    scene::Split::new(k, poses, images).unwrap()
}

fn config() -> NerfConfig {
    let mut c = NerfConfig::spec();
    c.model = ModelConfig {
        pos_freqs: 3,
        dir_freqs: Some(1),
        width: 32,
        depth: 3,
        skip: Some(2),
        feature: 16,
        colour_width: 16,
        ..ModelConfig::spec()
    };
    c.train.batch_rays = 96;
    c.train.chunk_rays = 40; // 96 = 40 + 40 + 16: the last chunk is short
    c.train.lr = 5e-3;
    c.train.seed = 9;
    c.render.samples = 16;
    c
}

fn params(t: &Trainer) -> Vec<f32> {
    t.field()
        .networks()
        .iter()
        .flat_map(|(_, n)| n.params().to_vec())
        .collect()
}

fn run(config: NerfConfig, steps: usize) -> (Vec<f64>, Vec<f32>) {
    let mut t = Trainer::new(config, &split()).unwrap();
    let losses = (0..steps).map(|_| t.step().unwrap().loss).collect();
    (losses, params(&t))
}

#[test]
fn training_lowers_the_loss() {
    let (losses, _) = run(config(), 60);
    let first: f64 = losses[..5].iter().sum::<f64>() / 5.0;
    let last: f64 = losses[55..].iter().sum::<f64>() / 5.0;
    assert!(last < 0.5 * first, "loss {first} -> {last}");
}

#[test]
fn the_same_seed_gives_the_same_bits_for_any_thread_count() {
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| run(config(), 5));
    let b = two.install(|| run(config(), 5));
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    let mut other = config();
    other.train.seed = 10;
    assert_ne!(run(other, 5).0, a.0, "another seed draws other rays");
}

#[test]
fn chunking_changes_only_rounding() {
    let mut whole = config();
    whole.train.chunk_rays = 96;
    let (la, pa) = run(config(), 3);
    let (lb, pb) = run(whole, 3);
    for (a, b) in la.iter().zip(&lb) {
        assert!((a - b).abs() <= 1e-5 * a.abs(), "{a} vs {b}");
    }
    let max = pa
        .iter()
        .zip(&pb)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(max < 1e-5, "parameters differ by {max}");
}

#[test]
fn a_resumed_run_is_bit_identical_to_an_uninterrupted_one() {
    let (full_losses, full_params) = run(config(), 8);
    let dir = tempfile::tempdir().unwrap();
    let mut t = Trainer::new(config(), &split()).unwrap();
    let mut losses: Vec<f64> = (0..4).map(|_| t.step().unwrap().loss).collect();
    checkpoint::save(dir.path(), &t).unwrap();
    drop(t);
    let mut t = checkpoint::resume(dir.path(), &split()).unwrap();
    assert_eq!(t.step_count(), 4);
    losses.extend((0..4).map(|_| t.step().unwrap().loss));
    assert_eq!(losses, full_losses);
    assert_eq!(params(&t), full_params);
}

#[test]
fn a_checkpoint_round_trips_and_names_its_tensors() {
    let dir = tempfile::tempdir().unwrap();
    let mut t = Trainer::new(config(), &split()).unwrap();
    t.step().unwrap();
    checkpoint::save(dir.path(), &t).unwrap();
    let l = checkpoint::load(dir.path()).unwrap();
    assert_eq!(&l.config, t.config());
    assert_eq!(l.step, 1);
    for (a, b) in l.adams.iter().zip(t.adams()) {
        assert_eq!((&a.m, &a.v, a.t), (&b.m, &b.v, b.t));
    }
    let back: Vec<f32> = l
        .field
        .networks()
        .iter()
        .flat_map(|(_, n)| n.params().to_vec())
        .collect();
    assert_eq!(back, params(&t));
    // config.json is the same configuration, for people and tools.
    let json: NerfConfig =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("config.json")).unwrap())
            .unwrap();
    assert_eq!(&json, t.config());
    let any = formats::load_checkpoint_any(dir.path().join("checkpoint.safetensors")).unwrap();
    for name in [
        "trunk.layers.0.weight",
        "head.layers.0.bias",
        "colour.layers.1.weight",
        "optim.trunk.m",
    ] {
        assert!(any.tensor(name).is_some(), "{name} missing");
    }
}

#[test]
fn a_truncated_checkpoint_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let t = Trainer::new(config(), &split()).unwrap();
    checkpoint::save(dir.path(), &t).unwrap();
    let path = dir.path().join("checkpoint.safetensors");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = checkpoint::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("checkpoint.safetensors"), "{e}");
}

#[test]
fn bad_configurations_are_refused() {
    let mut c = config();
    c.render.far = c.render.near;
    assert!(Trainer::new(c, &split()).is_err());
    let mut c = config();
    c.model.skip = Some(3); // depth 3: layers 0..3, a skip at 3 does not exist
    assert!(Trainer::new(c, &split()).is_err());
    let mut c = config();
    c.train.batch_rays = 0;
    assert!(Trainer::new(c, &split()).is_err());
}
