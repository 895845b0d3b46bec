//! Batched sweep points: a base scene and a grid (the cartesian product of
//! each swept key's values, last key fastest), every point's edits applied
//! and validated here, and a range of points run on the current rayon pool
//! with each point's summary built in the core (`metrics`) - so that a sweep
//! does no Python work per point.

use rayon::prelude::*;
use serde_json::{Map, Value};

use crate::error::{Error, SceneError};
use crate::metrics::{summarize, Summary};
use crate::record::Table;
use crate::scene::Scene;
use crate::schema;

/// The key whose sweep drops, at each point, the keys its kind does not take.
const KIND_KEY: &str = "boundary.kind";

/// A value Python could not turn into JSON (NaN, an object): the point is
/// refused with this message, as `Scene.with_values` would refuse it.
const REFUSED_VALUE: &str = "__granrs_refused__";

/// The swept keys and their values; point `i` takes, for each key, the
/// value at its digit of `i` in the mixed radix of the value counts.
///
/// Points run in another order: the `boundary.*` keys vary slowest, so
/// that the points of one boundary run together and reuse its response
/// kernel (the core caches the last few: `scheme::response::kernel_for`)
/// whatever order the keys were given in.
#[derive(Debug, Clone)]
pub struct Grid {
    pub keys: Vec<String>,
    pub values: Vec<Vec<Value>>,
    /// Keys from slowest to fastest in the run order.
    order: Vec<usize>,
}

impl Grid {
    pub fn new(keys: Vec<String>, values: Vec<Vec<Value>>) -> Result<Grid, SceneError> {
        if keys.len() != values.len() {
            return Err(SceneError::new(
                "",
                "a grid needs one list of values per key",
            ));
        }
        if let Some((k, _)) = keys.iter().zip(&values).find(|(_, v)| v.is_empty()) {
            return Err(SceneError::new(
                k.clone(),
                "a swept key needs at least one value",
            ));
        }
        let mut order: Vec<usize> = (0..keys.len()).collect();
        order.sort_by_key(|&k| !keys[k].starts_with("boundary."));
        Ok(Grid {
            keys,
            values,
            order,
        })
    }

    /// The point that runs `position`-th.
    pub fn point_at(&self, mut position: usize) -> usize {
        let mut digits = vec![0; self.keys.len()];
        for &k in self.order.iter().rev() {
            digits[k] = position % self.values[k].len();
            position /= self.values[k].len();
        }
        digits
            .iter()
            .zip(&self.values)
            .fold(0, |index, (d, v)| index * v.len() + d)
    }

    /// Points in the grid (1 for no key: the base scene itself).
    pub fn len(&self) -> usize {
        self.values.iter().map(Vec::len).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value index of each key at point `index`.
    pub fn digits(&self, mut index: usize) -> Vec<usize> {
        let mut d = vec![0; self.keys.len()];
        for (k, values) in self.values.iter().enumerate().rev() {
            d[k] = index % values.len();
            index /= values.len();
        }
        d
    }

    fn sweeps_kind(&self) -> bool {
        self.keys.iter().any(|k| k == KIND_KEY)
    }
}

/// The scene a sweep starts from: the keys the user gave (edits go there,
/// so that what other keys imply is derived anew at each point) and its
/// normalized form (which tells an integer key from a float one).
#[derive(Debug, Clone)]
pub struct Base {
    pub given: Value,
    pub normalized: Value,
}

/// One point's scene, and the keys dropped because its boundary kind does
/// not take them.
#[derive(Debug, Clone)]
pub struct PointScene {
    pub scene: Scene,
    pub dropped: Vec<String>,
}

impl Base {
    /// The given scene with point `index`'s edits applied (and, in a sweep
    /// over `boundary.kind`, the keys of other kinds dropped).
    pub fn edited(&self, grid: &Grid, index: usize) -> Result<(Value, Vec<String>), SceneError> {
        let mut given = self.given.clone();
        for ((key, values), d) in grid.keys.iter().zip(&grid.values).zip(grid.digits(index)) {
            assign(&mut given, key, &values[d], &self.normalized)?;
        }
        let dropped = if grid.sweeps_kind() {
            schema::drop_inapplicable(&mut given)
        } else {
            Vec::new()
        };
        Ok((given, dropped))
    }

    /// Point `index`'s validated scene.
    pub fn point(&self, grid: &Grid, index: usize) -> Result<PointScene, SceneError> {
        let (given, dropped) = self.edited(grid, index)?;
        Ok(PointScene {
            scene: Scene::from_value(given)?,
            dropped,
        })
    }
}

/// Set a dotted key in a scene's given keys (`granrs.Scene.with_values`
/// and every sweep point), creating missing tables; an integral float
/// becomes an integer where the normalized scene `reference` holds an
/// integer (so that a float grid can sweep a granule count).
pub fn assign(
    data: &mut Value,
    key: &str,
    value: &Value,
    reference: &Value,
) -> Result<(), SceneError> {
    if let Some(msg) = value.get(REFUSED_VALUE).and_then(Value::as_str) {
        return Err(SceneError::new(key, msg));
    }
    let parts: Vec<&str> = key.split('.').collect();
    if key.is_empty() || parts.iter().any(|p| p.is_empty()) {
        return Err(SceneError::new(
            key,
            "not a dotted scene key such as 'chains.0.mass_ratio'",
        ));
    }
    let index = |p: &str| {
        let digits = p.strip_prefix('-').unwrap_or(p);
        (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
            .then(|| p.parse::<i64>().ok())
            .flatten()
    };
    let mut old = Some(reference);
    for p in &parts {
        old = old.and_then(|node| match (node, index(p)) {
            (Value::Array(a), Some(i)) => {
                let i = if i < 0 { i + a.len() as i64 } else { i };
                usize::try_from(i).ok().and_then(|i| a.get(i))
            }
            (Value::Object(m), _) => m.get(*p),
            _ => None,
        });
    }
    let mut value = value.clone();
    if let (Some(Value::Number(o)), Value::Number(v)) = (old, &value) {
        if o.is_i64() || o.is_u64() {
            if let Some(f) = v.as_f64().filter(|f| f.fract() == 0.0 && f.abs() < 9.0e15) {
                if !(v.is_i64() || v.is_u64()) {
                    value = Value::from(f as i64);
                }
            }
        }
    }
    let mut node = data;
    for (depth, p) in parts.iter().enumerate() {
        let last = depth == parts.len() - 1;
        let parent = parts[..depth].join(".");
        match node {
            Value::Array(a) => {
                let Some(i) = index(p) else {
                    return Err(SceneError::new(
                        key,
                        format!("'{parent}' is a list, so '{p}' must be an integer index"),
                    ));
                };
                let n = a.len() as i64;
                if !(-n <= i && i < n) {
                    return Err(SceneError::new(
                        key,
                        format!("index {i} out of range, the scene has {n} entries at '{parent}'"),
                    ));
                }
                let i = if i < 0 { i + n } else { i } as usize;
                if last {
                    a[i] = value;
                    return Ok(());
                }
                node = &mut a[i];
            }
            Value::Object(m) => {
                if last {
                    m.insert((*p).to_string(), value);
                    return Ok(());
                }
                let next_is_index = index(parts[depth + 1]).is_some();
                node = m.entry(*p).or_insert_with(|| {
                    if next_is_index {
                        Value::Array(Vec::new())
                    } else {
                        Value::Object(Map::new())
                    }
                });
            }
            _ => {
                return Err(SceneError::new(
                    key,
                    format!("'{parent}' is a value, not a table or list"),
                ))
            }
        }
    }
    Ok(())
}

/// Every point of the grid validated (on the current rayon pool): the
/// refused ones, by index.
pub fn check(base: &Base, grid: &Grid) -> Vec<(usize, SceneError)> {
    let mut refused: Vec<(usize, SceneError)> = (0..grid.len())
        .into_par_iter()
        .filter_map(|i| base.point(grid, i).err().map(|e| (i, e)))
        .collect();
    refused.sort_by_key(|(i, _)| *i);
    refused
}

/// How one point ended.
#[derive(Debug)]
pub struct PointRun {
    pub index: usize,
    pub dropped: Vec<String>,
    pub outcome: Result<(Summary, Vec<Table>), Error>,
}

/// Run the points at run positions `range` (`Grid::point_at`) on the
/// current rayon pool, each on one thread unless its scene sets
/// `solver.threads`. `run`
/// runs one validated scene (the caller's observer, e.g. one that can
/// cancel); `keep` says which tables a point hands back (the rest are
/// dropped once its summary is built).
pub fn run_points(
    base: &Base,
    grid: &Grid,
    range: std::ops::Range<usize>,
    keep: &(dyn Fn(&str) -> bool + Sync),
    run: &(dyn Fn(&Scene) -> Result<crate::solve::Output, Error> + Sync),
) -> Vec<PointRun> {
    range
        .into_par_iter()
        .map(|position| {
            let index = grid.point_at(position);
            let (dropped, outcome) = match base.edited(grid, index) {
                Err(e) => (Vec::new(), Err(Error::Scene(e))),
                Ok((mut given, dropped)) => {
                    one_thread(&mut given);
                    let outcome = Scene::from_value(given)
                        .map_err(Error::Scene)
                        .and_then(|scene| run(&scene))
                        .map(|out| {
                            let (summary, tables) = summarize(out);
                            let tables = tables.into_iter().filter(|t| keep(t.name)).collect();
                            (summary, tables)
                        });
                    (dropped, outcome)
                }
            };
            PointRun {
                index,
                dropped,
                outcome,
            }
        })
        .collect()
}

/// A point's threads: one, unless its scene says otherwise - the points
/// already fill the pool.
fn one_thread(given: &mut Value) {
    if let Some(top) = given.as_object_mut() {
        if let Value::Object(solver) = top
            .entry("solver")
            .or_insert_with(|| Value::Object(Map::new()))
        {
            solver.entry("threads").or_insert(Value::from(1));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn base() -> Base {
        let given = json!({
            "t_end": 2.0,
            "boundary": {"kind": "membrane", "size": [20.0, 20.0], "density": 1.0, "tension": 1.0,
                         "modes": [4, 4], "patch_radius": 0.5},
            "chains": [{"kind": "dimer", "granules": 4, "mass_ratio": 0.5, "velocity": 1.0, "at": [10.0, 10.0]}],
            "solver": {"method": "iterative", "dt": 0.01},
        });
        let normalized: Value =
            serde_json::from_str(&Scene::from_value(given.clone()).unwrap().to_json()).unwrap();
        Base { given, normalized }
    }

    #[test]
    fn grid_points_run_last_key_fastest() {
        let g = Grid::new(
            vec!["a".into(), "b".into()],
            vec![vec![json!(1), json!(2)], vec![json!(3), json!(4), json!(5)]],
        )
        .unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(g.digits(0), vec![0, 0]);
        assert_eq!(g.digits(4), vec![1, 1]);
        assert!(Grid::new(vec!["a".into()], vec![vec![]]).is_err());
        // boundary keys run slowest: every point once, a boundary's together
        let g = Grid::new(
            vec!["chains.0.mass_ratio".into(), "boundary.foundation".into()],
            vec![vec![json!(1), json!(2), json!(3)], vec![json!(0), json!(1)]],
        )
        .unwrap();
        let order: Vec<usize> = (0..6).map(|p| g.point_at(p)).collect();
        assert_eq!(order, vec![0, 2, 4, 1, 3, 5]);
    }

    #[test]
    fn edits_and_refusals_name_the_key() {
        let b = base();
        let g = Grid::new(
            vec!["chains.0.granules".into(), "chains.0.mass_ratio".into()],
            vec![vec![json!(6.0)], vec![json!(0.3), json!(-1.0)]],
        )
        .unwrap();
        let p = b.point(&g, 0).unwrap();
        assert!(p.scene.to_json().contains("\"granules\":6"));
        let refused = check(&b, &g);
        assert_eq!(refused.len(), 1);
        assert_eq!(refused[0].0, 1);
        assert_eq!(refused[0].1.key, "chains.0.mass_ratio");
        let g = Grid::new(vec!["chains.3.velocity".into()], vec![vec![json!(1.0)]]).unwrap();
        let e = b.point(&g, 0).unwrap_err();
        assert!(e.to_string().contains("index 3 out of range"), "{e}");
    }

    #[test]
    fn a_kind_sweep_drops_what_the_kind_does_not_take() {
        let b = base();
        let g = Grid::new(
            vec![KIND_KEY.into()],
            vec![vec![json!("membrane"), json!("wall")]],
        )
        .unwrap();
        let membrane = b.point(&g, 0).unwrap();
        assert!(membrane.dropped.is_empty());
        let wall = b.point(&g, 1).unwrap();
        for key in [
            "boundary.density",
            "boundary.tension",
            "boundary.modes",
            "chains.0.at",
        ] {
            assert!(wall.dropped.iter().any(|d| d == key), "{:?}", wall.dropped);
        }
        let g = Grid::new(vec![KIND_KEY.into()], vec![vec![json!("free")]]).unwrap();
        assert!(b.point(&g, 0).is_ok());
    }
}
