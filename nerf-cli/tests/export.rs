//! `nerf export mesh|points` end to end: a fast model trained briefly on the built-in scene,
//! whose surfaces are known exactly, meshed and turned into points; their distances to the
//! true surfaces; and the flags that are refused.

use std::process::Output;

mod common;
use common::{argv, builtin_train, nerf, ply_count, stderr, stdout};

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "failed: {}", stderr(&o));
    o
}

/// Mean and 95th percentile.
fn mean_p95(mut d: Vec<f64>) -> (f64, f64) {
    d.sort_by(f64::total_cmp);
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (mean, d[(d.len() * 95 / 100).min(d.len() - 1)])
}

/// The visible true surface: the exact hits of every 3rd pixel-centre ray of the training views.
fn true_surface_points() -> Vec<[f32; 3]> {
    let p = scene::procedural_scene(&scene::ProceduralOptions::default()).unwrap();
    let train = &p.dataset.train;
    let per = train.pixels_per_image();
    let mut pts = Vec::new();
    for view in (0..train.len()).step_by(5) {
        let rays = train.image_rays(view).unwrap();
        for i in (0..per).step_by(3) {
            let t = p.train_depth[view * per + i];
            if t.is_finite() {
                pts.push(rays.point_at(i, t));
            }
        }
    }
    pts
}

/// Whether `p` lies in space that some of the training cameras see in the true scene, or at
/// most `behind` (world units) behind the first true surface along a line of sight: inside a
/// camera's view and with no true surface nearer by more than `behind`. Deeper inside a solid,
/// or under the ground that no camera sees from below, the images say nothing.
fn seen(truth: &scene::AnalyticScene, train: &scene::Split, p: [f32; 3], behind: f32) -> bool {
    let k = train.intrinsics();
    (0..train.len()).step_by(4).any(|view| {
        let pose = &train.poses()[view];
        let c = pose.inverse().transform_point(p);
        if c[2] <= 0.0 {
            return false;
        }
        let (u, v) = (k.fx() * c[0] / c[2] + k.cx(), k.fy() * c[1] / c[2] + k.cy());
        if !(u >= 0.0 && v >= 0.0 && u < k.width() as f32 && v < k.height() as f32) {
            return false;
        }
        let o = pose.origin();
        let d: [f32; 3] = std::array::from_fn(|a| p[a] - o[a]);
        let len = d.iter().map(|x| x * x).sum::<f32>().sqrt();
        // t is in units of |d|: the point is at t = 1.
        truth
            .intersect(o, d)
            .is_none_or(|h| h.t >= 1.0 - behind / len)
    })
}

#[test]
fn the_mesh_and_points_of_a_fast_model_lie_on_the_builtin_scenes_surfaces() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(nerf(
        d,
        &builtin_train("--preset fast --seed 3", "500", 2, "run"),
    ));
    let o = ok(nerf(d, &argv("export mesh run --resolution 160")));
    assert!(stdout(&o).contains("triangles"), "{}", stdout(&o));
    let mesh_ply = d.join("run/mesh.ply");
    let (nv, nf) = (ply_count(&mesh_ply, "vertex"), ply_count(&mesh_ply, "face"));
    assert!(nv > 1000 && nf > 2000, "{nv} vertices, {nf} faces");
    // The figures, through the library on the same run (as OBJ this time).
    let run = session::data::load_run(&d.join("run")).unwrap();
    let model = &run.checkpoint.model;
    let aabb = session::export::mesh_box(model, None).unwrap();
    let side = (0..3)
        .map(|a| aabb.max()[a] - aabb.min()[a])
        .fold(0.0, f32::max) as f64;
    let options = session::export::MeshOptions {
        resolution: 160,
        threshold: session::export::MeshOptions::DEFAULT_THRESHOLD,
    };
    let m = session::export::export_mesh(model, aabb, options, &d.join("m.obj"), &mut |_, _| {})
        .unwrap();
    assert_eq!(
        m.mesh.positions.len(),
        nv,
        "the CLI and the library give the same mesh"
    );
    let truth = scene::AnalyticScene::builtin();
    let data = run_dataset();
    // Mesh to truth: the distance to the nearest true surface of every vertex in space the
    // cameras see or at most 0.1 (3 % of the box side) behind a surface they see (deeper inside
    // a solid, or under the ground, is in no image).
    let seen_vertices: Vec<[f32; 3]> = m
        .mesh
        .positions
        .iter()
        .copied()
        .filter(|&p| seen(&truth, &data.train, p, 0.1))
        .collect();
    assert!(
        seen_vertices.len() > nv / 4,
        "{} of {nv} vertices seen",
        seen_vertices.len()
    );
    let (to_truth, to_truth_95) = mean_p95(
        seen_vertices
            .iter()
            .map(|&p| truth.signed_distance(p).abs())
            .collect(),
    );
    // Truth to mesh: the visible true surface's distance to the mesh.
    let (to_mesh, to_mesh_95) = mean_p95(
        m.mesh
            .distances(&true_surface_points())
            .into_iter()
            .map(f64::from)
            .collect(),
    );
    eprintln!(
        "box side {side:.3}: mesh -> truth mean {:.2} % p95 {:.2} %, truth -> mesh mean {:.2} % \
         p95 {:.2} % of the side",
        100.0 * to_truth / side,
        100.0 * to_truth_95 / side,
        100.0 * to_mesh / side,
        100.0 * to_mesh_95 / side
    );
    // Stated bounds (fractions of the box side, 3.01 here): mean under 2 %, 95th percentile
    // under 5 %, both ways. Measured (AMD EPYC, seed 3, 500 steps, 160^3 nodes): mesh -> truth
    // 1.1 % and 2.7 % (73 % of the vertices seen), truth -> mesh 0.6 % and 1.4 %.
    for (what, mean, p95) in [
        ("mesh -> truth", to_truth, to_truth_95),
        ("truth -> mesh", to_mesh, to_mesh_95),
    ] {
        assert!(
            mean / side < 0.02 && p95 / side < 0.05,
            "{what}: mean {mean}, p95 {p95}"
        );
    }
    // The OBJ holds the same triangles, and the colours are the scene's: the vertices near the
    // red sphere's top (0.35, -0.25, 0.3) are red.
    let obj = std::fs::read_to_string(d.join("m.obj")).unwrap();
    assert_eq!(
        obj.lines().filter(|l| l.starts_with("f ")).count(),
        m.mesh.len()
    );
    let red: Vec<Vec<f32>> = obj
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            l.split(' ')
                .map(|x| x.parse().unwrap())
                .collect::<Vec<f32>>()
        })
        .filter(|v| {
            let d: f32 = [v[0] - 0.35, v[1] + 0.25, v[2] - 0.3]
                .iter()
                .map(|x| x * x)
                .sum();
            d.sqrt() < 0.08
        })
        .collect();
    assert!(!red.is_empty());
    for v in &red {
        assert!(
            v[3] > 0.5 && v[4] < 0.4 && v[5] < 0.4,
            "top of the red sphere: {v:?}"
        );
    }

    // Points: at the rendered depth of the training views, on the surfaces too.
    let o = ok(nerf(d, &argv("export points run --stride 4")));
    assert!(stdout(&o).contains("points from"), "{}", stdout(&o));
    let np = ply_count(&d.join("run/points.ply"), "vertex");
    let options = session::export::PointsOptions {
        stride: 4,
        opacity: 0.9,
    };
    let p = session::export::export_points(model, &data, options, &d.join("p.ply"), &mut |_, _| {})
        .unwrap();
    assert_eq!(p.points.len(), np);
    assert!(np > 3000, "{np} points");
    let (pm, p95) = mean_p95(
        p.points
            .iter()
            .map(|(q, _)| truth.signed_distance(*q).abs())
            .collect(),
    );
    eprintln!(
        "{np} points: to truth mean {:.2} % p95 {:.2} % of the side",
        100.0 * pm / side,
        100.0 * p95 / side
    );
    assert!(
        pm / side < 0.02 && p95 / side < 0.05,
        "points -> truth: mean {pm}, p95 {p95}"
    );
}

fn run_dataset() -> scene::Dataset {
    scene::procedural_scene(&scene::ProceduralOptions::default())
        .unwrap()
        .dataset
}
