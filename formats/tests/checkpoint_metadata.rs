//! `load_checkpoint_metadata` reads the header alone: the same map as a full load, and a
//! clear error naming the file when the header is cut short.

use formats::{load_checkpoint_any, load_checkpoint_metadata, save_checkpoint, TensorRef};

#[test]
fn metadata_alone_equals_the_full_loads_and_a_cut_header_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ck.safetensors");
    let w = [1.0f32, 2.0, 3.0, 4.0];
    let t = [TensorRef {
        name: "w",
        shape: &[2, 2],
        data: &w,
    }];
    save_checkpoint(&path, &t, &[("config", "{\"a\":1}"), ("step", "7")]).unwrap();
    let meta = load_checkpoint_metadata(&path).unwrap();
    assert_eq!(meta, load_checkpoint_any(&path).unwrap().metadata);
    assert_eq!(meta.get("step").map(String::as_str), Some("7"));

    let bytes = std::fs::read(&path).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    std::fs::write(&path, &bytes[..8 + header_len / 2]).unwrap();
    let e = load_checkpoint_metadata(&path).unwrap_err().to_string();
    assert!(e.contains("ck.safetensors") && e.contains("header"), "{e}");
    std::fs::write(&path, &bytes[..5]).unwrap();
    let e = load_checkpoint_metadata(&path).unwrap_err().to_string();
    assert!(e.contains("ck.safetensors"), "{e}");
}
