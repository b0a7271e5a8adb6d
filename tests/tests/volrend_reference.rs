//! The course's volume-rendering check: `volrend_reference.json` holds 10 rays x 64 samples of
//! sigma and rgb (torch's seeded RNG), a constant step size, and the published colours; the
//! composited colours must match within the course's `allclose` (`atol + rtol * |expected|`).

use volume::{composite, reference, CompositeInput};

fn floats(v: &serde_json::Value, what: &str) -> Vec<f32> {
    fn flatten(v: &serde_json::Value, out: &mut Vec<f32>, what: &str) {
        match v {
            serde_json::Value::Array(a) => a.iter().for_each(|x| flatten(x, out, what)),
            serde_json::Value::Number(n) => out.push(n.as_f64().expect("number") as f32),
            other => panic!("{what}: unexpected JSON value {other}"),
        }
    }
    let mut out = Vec::new();
    flatten(v, &mut out, what);
    out
}

#[test]
fn composite_matches_the_course_volrend_reference() {
    let Some(path) = tests::data_file(
        "composite_matches_the_course_volrend_reference",
        "volrend_reference.json",
    ) else {
        return;
    };
    let text = std::fs::read_to_string(&path).expect("readable JSON");
    let json: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    let step = json["step_size"].as_f64().expect("step_size") as f32;
    let rtol = json["rtol"].as_f64().expect("rtol");
    let atol = json["atol"].as_f64().expect("atol");
    let rays = json["sigmas"]
        .as_array()
        .expect("sigmas [rays][samples]")
        .len();
    let sigmas = floats(&json["sigmas"], "sigmas");
    let rgbs = floats(&json["rgbs"], "rgbs");
    let expected = floats(&json["expected"], "expected");
    assert_eq!(rays, 10);
    let samples = sigmas.len() / rays;
    assert_eq!(
        (samples, rgbs.len(), expected.len()),
        (64, rays * 64 * 3, rays * 3)
    );

    let deltas = vec![step; sigmas.len()];
    let input = CompositeInput::new(samples, &sigmas, &rgbs, &deltas);
    let out = composite(&input).expect("valid input");
    let want64 = reference::composite(&input).expect("valid input");
    for (i, (&got, &want)) in out.rgb.iter().zip(&expected).enumerate() {
        let tol = atol + rtol * (want as f64).abs();
        let err = (got as f64 - want as f64).abs();
        assert!(
            err <= tol,
            "ray {} channel {}: got {got}, expected {want} (error {err:e} > {tol:e})",
            i / 3,
            i % 3
        );
        // The f32 fast path also agrees with the f64 reference far more tightly than the
        // published 4 decimals.
        assert!((got as f64 - want64.rgb[i]).abs() < 1e-6);
    }
}
