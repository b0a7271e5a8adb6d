//! Checkpoints of the fast field: the same two files as the spec model's
//! (`checkpoint.safetensors` + `config.json`, both atomic), with the hash tables, both
//! networks, the Adam moments and the occupancy grid's densities, so that the file alone
//! renders (through the grid) and resumes.

use std::path::Path;

use formats::{load_checkpoint, save_checkpoint, write_json_atomic, TensorRef, CONFIG_KEY};
use mlp::Adam;
use sampling::OccupancyGrid;

use crate::checkpoint::{checkpoint_path, read_header, Header, CHECKPOINT_FILE, CONFIG_FILE};
use crate::error::{Error, Result};
use crate::fast::config::FastConfig;
use crate::fast::field::FastField;
use crate::fast::train::{
    adam_configs, density_threshold, new_occupancy_grid, training_cut, FastTrainer,
};

/// The `format` metadata value of fast checkpoints.
pub const FORMAT: &str = "nerf-rs/fast-field/1";

/// The optimiser names of the parts of [`FastField::params`] (the last two only with a
/// learned background).
const PARTS: [&str; 5] = [
    "grid",
    "density",
    "colour",
    "background.grid",
    "background.net",
];
const OCCUPANCY: &str = "occupancy.density";
const RENDER_OCCUPANCY: &str = "render_occupancy.density";

/// A fast checkpoint read back.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The configuration it was trained with.
    pub config: FastConfig,
    /// The field with its trained parameters.
    pub field: FastField,
    /// The optimisers of the parts of [`FastField::params`]: the tables, the density network
    /// and the colour network (and a learned background's tables and network).
    pub adams: Vec<Adam>,
    /// The training occupancy grid (densities and occupied cells), to resume with.
    pub grid: OccupancyGrid,
    /// The grid to render with ([`render_occupancy`](crate::fast::render_occupancy) at the
    /// time of saving).
    pub render_grid: OccupancyGrid,
    /// Steps taken.
    pub step: u64,
    /// Rays of the next batch (the adaptive batch size, so that a resumed run continues
    /// exactly).
    pub batch_rays: usize,
}

/// Writes `dir/checkpoint.safetensors` (everything, the [`FastConfig`] in its metadata, and
/// `render_grid`, the trainer's [`render_grid`](FastTrainer::render_grid)) and
/// `dir/config.json` (`config_file`: any value describing the run).
pub fn save(
    dir: impl AsRef<Path>,
    trainer: &FastTrainer,
    render_grid: &OccupancyGrid,
    config_file: &impl serde::Serialize,
) -> Result<()> {
    let dir = dir.as_ref();
    let field = trainer.field();
    let params = field.params();
    let infos = field.tensors();
    let adams = trainer.adams();
    let shapes: Vec<Vec<usize>> = params.iter().map(|p| vec![p.len()]).collect();
    let names: Vec<(String, String)> = PARTS
        .iter()
        .map(|n| (format!("optim.{n}.m"), format!("optim.{n}.v")))
        .collect();
    let mut tensors: Vec<TensorRef> = infos
        .iter()
        .map(|(i, t)| TensorRef {
            name: &t.name,
            shape: &t.shape,
            data: &params[*i][t.range.clone()],
        })
        .collect();
    for i in 0..params.len() {
        tensors.push(TensorRef {
            name: &names[i].0,
            shape: &shapes[i],
            data: &adams[i].m,
        });
        tensors.push(TensorRef {
            name: &names[i].1,
            shape: &shapes[i],
            data: &adams[i].v,
        });
    }
    let occ = trainer.occupancy();
    let occ_shape = [occ.n_cells()];
    tensors.push(TensorRef {
        name: OCCUPANCY,
        shape: &occ_shape,
        data: occ.density(),
    });
    if render_grid.n_cells() != occ.n_cells() {
        return Err(Error::config(
            "render grid",
            "of the training grid's resolution",
            render_grid.resolution(),
        ));
    }
    tensors.push(TensorRef {
        name: RENDER_OCCUPANCY,
        shape: &occ_shape,
        data: render_grid.density(),
    });
    let config_json = serde_json::to_string(trainer.config()).map_err(|e| Error::ConfigFile {
        path: dir.join(CONFIG_FILE),
        source: e,
    })?;
    let step = trainer.step_count().to_string();
    let batch_rays = trainer.batch_rays().to_string();
    let t: Vec<(String, String)> = PARTS
        .iter()
        .zip(adams)
        .map(|(n, a)| (format!("optim.{n}.t"), a.t.to_string()))
        .collect();
    let mut metadata = vec![
        ("format", FORMAT),
        (CONFIG_KEY, config_json.as_str()),
        ("step", step.as_str()),
        ("batch_rays", batch_rays.as_str()),
    ];
    metadata.extend(t.iter().map(|(k, v)| (k.as_str(), v.as_str())));
    save_checkpoint(dir.join(CHECKPOINT_FILE), &tensors, &metadata)?;
    write_json_atomic(dir.join(CONFIG_FILE), config_file)?;
    Ok(())
}

/// Reads a fast checkpoint (a run directory or the file); every tensor's name, shape and
/// finiteness is checked against its configuration.
pub fn load(dir_or_file: impl AsRef<Path>) -> Result<Loaded> {
    let path = checkpoint_path(dir_or_file.as_ref());
    let header: Header<FastConfig> = read_header(&path, FORMAT, |c: &FastConfig| c.validate())?;
    let config = header.config.clone();
    // Before anything is allocated: a configuration the file cannot hold is refused.
    header.check_capacity(fast_min_values(&config))?;
    let bad = |reason: String| header.bad(reason);
    let meta_u64 = |key: &str| header.u64(key);
    let step = meta_u64("step")?;
    let batch_rays = meta_u64("batch_rays")? as usize;
    if !(1..=config.max_rays).contains(&batch_rays) {
        return Err(bad(format!(
            "metadata `batch_rays` is {batch_rays}, expected 1..={}",
            config.max_rays
        )));
    }
    let mut field = FastField::new(&config)?;
    let mut grid = new_occupancy_grid(&config)?;
    let infos = field.tensors();
    let shapes: Vec<[usize; 1]> = field.params().iter().map(|p| [p.len()]).collect();
    let names: Vec<(String, String)> = PARTS
        .iter()
        .map(|n| (format!("optim.{n}.m"), format!("optim.{n}.v")))
        .collect();
    let occ_shape = [grid.n_cells()];
    let mut expected: Vec<(&str, &[usize])> = infos
        .iter()
        .map(|(_, t)| (t.name.as_str(), t.shape.as_slice()))
        .collect();
    for i in 0..shapes.len() {
        expected.push((&names[i].0, &shapes[i]));
        expected.push((&names[i].1, &shapes[i]));
    }
    expected.push((OCCUPANCY, &occ_shape));
    expected.push((RENDER_OCCUPANCY, &occ_shape));
    let ck = load_checkpoint(&path, &expected)?;
    {
        let mut params = field.params_mut();
        for (k, (i, t)) in infos.iter().enumerate() {
            params[*i][t.range.clone()].copy_from_slice(&ck.tensors[k].data);
        }
    }
    let base = infos.len();
    let configs = adam_configs(&config);
    let mut adams = Vec::with_capacity(shapes.len());
    for (i, part) in PARTS.iter().enumerate().take(shapes.len()) {
        adams.push(Adam::from_state(
            configs[i],
            ck.tensors[base + 2 * i].data.clone(),
            ck.tensors[base + 2 * i + 1].data.clone(),
            meta_u64(&format!("optim.{part}.t"))?,
        )?);
    }
    let mut render_grid = grid.clone();
    let cells: Vec<u32> = (0..grid.n_cells() as u32).collect();
    let grids = 2 * shapes.len();
    for (k, g) in [(grids, &mut grid), (grids + 1, &mut render_grid)] {
        let occ = &ck.tensors[base + k].data;
        if let Some(i) = occ.iter().position(|d| *d < 0.0) {
            return Err(bad(format!(
                "{} {} of cell {i} is negative",
                expected[base + k].0,
                occ[i]
            )));
        }
        g.update(occ, &cells, 0.0)?;
    }
    // The cut of the last update, which ran at the start of a step before this one.
    let last_update = step.saturating_sub(1) / config.grid_every * config.grid_every;
    grid.refresh_occupancy_above(training_cut(&config, &grid, last_update))?;
    render_grid.refresh_occupancy(config.render_grid_margin * density_threshold(&config))?;
    render_grid.dilate(config.render_grid_dilation);
    Ok(Loaded {
        config,
        field,
        adams,
        grid,
        render_grid,
        step,
        batch_rays,
    })
}

/// A lower bound of the f32 values a fast checkpoint of `c` holds: both occupancy grids
/// (`grid_resolution^3` each) and, times 3 (parameters and both Adam moments), the weights of
/// the density network (`levels F x hidden + hidden x 16`) and of the colour network's hidden
/// layers after the first (`(colour_layers - 1) x hidden^2`) and of the tables (`levels F`
/// times `min(2^log2_table_size, base_resolution^3)`).
fn fast_min_values(c: &FastConfig) -> u128 {
    let r = c.grid_resolution as u128;
    let h = c.hidden as u128;
    let inputs = c.levels as u128 * c.features_per_level as u128;
    let weights = inputs * h + 16 * h + (c.colour_layers as u128).saturating_sub(1) * h * h;
    // Each level's table: 2^log2_table_size entries, or fewer for a level that fits densely
    // (at least base_resolution^3 cells).
    let base = c.base_resolution as u128;
    let entries = (1u128 << c.log2_table_size.min(64)).min(base * base * base);
    let tables = inputs * entries;
    2 * r * r * r + 3 * (weights + tables)
}

/// Resumes a fast run from its directory on the given training split.
pub fn resume(dir: impl AsRef<Path>, train: &scene::Split) -> Result<FastTrainer> {
    let l = load(dir)?;
    let mut t = FastTrainer::from_parts(l.config, l.field, Some(l.adams), l.grid, l.step, train)?;
    t.set_batch_rays(l.batch_rays)?;
    Ok(t)
}
