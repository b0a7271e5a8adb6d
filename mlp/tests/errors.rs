//! Bad arguments are typed errors, not panics.

use mlp::{mse, Activation, Adam, AdamConfig, Cache, Error, Linear, Mlp, MlpConfig};

#[test]
fn bad_configs_are_rejected() {
    assert_eq!(
        Mlp::new(&MlpConfig::new(vec![3])).unwrap_err(),
        Error::TooFewWidths { got: 1 }
    );
    assert_eq!(
        Mlp::new(&MlpConfig::new(vec![3, 0, 2])).unwrap_err(),
        Error::ZeroWidth { index: 1 }
    );
    assert_eq!(
        Mlp::new(&MlpConfig::new(vec![3, 4, 2]).with_skips(vec![0])).unwrap_err(),
        Error::SkipOutOfRange { skip: 0, layers: 2 }
    );
    assert_eq!(
        Mlp::new(&MlpConfig::new(vec![3, 4, 2]).with_skips(vec![2])).unwrap_err(),
        Error::SkipOutOfRange { skip: 2, layers: 2 }
    );
    assert_eq!(
        Mlp::new(&MlpConfig::new(vec![3, 4, 4, 2]).with_skips(vec![1, 1])).unwrap_err(),
        Error::DuplicateSkip { skip: 1 }
    );
    let e = Mlp::new(&MlpConfig::new(vec![3, 2]).with_output(Activation::Softplus { beta: -1.0 }))
        .unwrap_err();
    assert!(e.to_string().contains("softplus beta"), "{e}");
    assert!(Linear::new(0, 3).is_err());
    let net = Mlp::new(&MlpConfig::new(vec![3, 2])).unwrap();
    assert!(net.with_row_chunk(0).is_err());
}

#[test]
fn mismatched_buffers_are_rejected() {
    let net = Mlp::new(&MlpConfig::new(vec![3, 4, 2]).with_skips(vec![1])).unwrap();
    let mut cache = Cache::new();
    let e = net.forward_train(&[0.0; 5], 2, &mut cache).unwrap_err();
    assert_eq!(e.to_string(), "MLP input x has length 5, expected 6");
    net.forward_train(&[0.0; 6], 2, &mut cache).unwrap();
    let mut grads = net.zero_grads();
    assert!(matches!(
        net.backward(&mut cache, &[0.0; 3], &mut grads, None),
        Err(Error::Length {
            what: "MLP grad_out",
            ..
        })
    ));
    assert!(matches!(
        net.backward(&mut cache, &[0.0; 4], &mut grads[1..], None),
        Err(Error::Length {
            what: "MLP grads",
            ..
        })
    ));
    let mut gi = vec![0.0; 5];
    assert!(matches!(
        net.backward(&mut cache, &[0.0; 4], &mut grads, Some(&mut gi)),
        Err(Error::Length {
            what: "MLP grad_input",
            ..
        })
    ));
    assert!(net.forward_inference(&[0.0; 7], 2).is_err());
    // A cache of another MLP.
    let other = Mlp::new(&MlpConfig::new(vec![3, 5, 2])).unwrap();
    let mut other_grads = other.zero_grads();
    assert!(matches!(
        other.backward(&mut cache, &[0.0; 4], &mut other_grads, None),
        Err(Error::CacheMismatch { .. })
    ));
    assert!(net
        .accumulate_gradients(&[0.0; 6], 2, 0, &mut cache, &mut grads, None, |_, _, _| 0.0)
        .is_err());
}

#[test]
fn a_cache_of_the_same_widths_but_other_activations_is_refused() {
    let config = MlpConfig::new(vec![3, 4, 2]).with_skips(vec![1]);
    let relu = Mlp::new(&config).unwrap();
    let mut cache = Cache::new();
    relu.forward_train(&[0.5; 6], 2, &mut cache).unwrap();
    let mut grads = relu.zero_grads();
    for other in [
        config.clone().with_hidden(Activation::Sigmoid),
        config.clone().with_output(Activation::softplus()),
        config
            .clone()
            .with_output(Activation::Softplus { beta: 2.0 }),
    ] {
        let other = Mlp::new(&other).unwrap();
        let e = other
            .backward(&mut cache, &[0.0; 4], &mut grads, None)
            .unwrap_err();
        assert!(matches!(e, Error::CacheMismatch { .. }), "{e}");
        assert!(e.to_string().contains("activations"), "{e}");
    }
    // The MLP that filled it still may use it.
    relu.backward(&mut cache, &[0.0; 4], &mut grads, None)
        .unwrap();
}

#[test]
fn linear_parameter_views_check_the_length() {
    let layer = Linear::new(2, 3).unwrap();
    let params = [0.0f32; 9]; // 2 * 3 + 3
    assert_eq!(layer.weight(&params).unwrap().len(), 6);
    assert_eq!(layer.bias(&params).unwrap().len(), 3);
    for len in [0, 5, 8, 10] {
        let p = vec![0.0f32; len];
        assert!(
            matches!(layer.weight(&p), Err(Error::Length { got, expected: 9, .. }) if got == len)
        );
        assert!(layer.bias(&p).is_err(), "bias of {len} values");
    }
}

#[test]
fn adam_checks_every_state_length() {
    let mut params = [1.0f32; 3];
    let grads = [0.5f32; 3];
    // m of the right length, v shorter: an error, not a silent partial update.
    let mut adam = Adam::from_state(AdamConfig::default(), vec![0.0; 3], vec![0.0; 3], 0).unwrap();
    adam.v.truncate(2);
    let e = adam.step(&mut params, &grads).unwrap_err();
    assert!(e.to_string().contains("second moments"), "{e}");
    assert_eq!(params, [1.0; 3], "nothing changed");
    assert_eq!(adam.t, 0);
    adam.v.push(0.0);
    adam.m.truncate(1);
    assert!(adam.step(&mut params, &grads).is_err());
    adam.m.resize(3, 0.0);
    adam.step(&mut params, &grads).unwrap();
    assert_eq!(adam.t, 1);
    assert!(params.iter().all(|&p| p < 1.0));
}

#[test]
fn bad_optimiser_and_loss_arguments_are_rejected() {
    assert!(Adam::new(AdamConfig::with_lr(0.0), 3).is_err());
    assert!(Adam::new(
        AdamConfig {
            beta2: 1.0,
            ..AdamConfig::default()
        },
        3
    )
    .is_err());
    let mut adam = Adam::new(AdamConfig::default(), 3).unwrap();
    assert!(adam.step(&mut [0.0; 3], &[0.0; 2]).is_err());
    assert!(adam.step(&mut [0.0; 2], &[0.0; 2]).is_err());
    assert_eq!(adam.t, 0, "a rejected step does not count");
    assert!(mse(&[0.0; 3], &[0.0; 2]).is_err());
    assert!(Activation::Relu.backward(&[0.0; 2], &[0.0; 3]).is_err());
}

#[test]
fn zero_rows_are_allowed() {
    let net = Mlp::new(&MlpConfig::new(vec![3, 4, 2])).unwrap();
    let mut cache = Cache::new();
    assert!(net.forward_train(&[], 0, &mut cache).unwrap().is_empty());
    let mut grads = net.zero_grads();
    net.backward(&mut cache, &[], &mut grads, None).unwrap();
    assert!(grads.iter().all(|&g| g == 0.0));
}
