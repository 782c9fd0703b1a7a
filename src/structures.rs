//! The accelerator registry: every structure by name, with its parameters, as
//! used on the command line (`NAME[:k=v,...]`, or `all`).

use glam::DVec3;
use penumbra_accel::{Accelerator, BruteForce, Refined};
use penumbra_bsp::BspTree;
use penumbra_kdop::KdopBvh;
use penumbra_obb::ObbTree;
use penumbra_octree::Octree;
use penumbra_voxel::VoxelGrid;

/// The structure `penumbra run` uses without `--accel`: the fewest
/// instructions for all five classes on the generated interior.
pub const DEFAULT: &str = "kdop:k=6,refine=wedge";

/// The structures and parameter sets run by `--accel all`, in report order.
pub const ALL: &[&str] = &[
    "brute",
    "voxel:res=20",
    "voxel:res=30",
    "voxel:res=50",
    "octree",
    "kdop:k=6",
    "kdop:k=14",
    "kdop:k=18",
    "kdop:k=26",
    "kdop:k=18,test=wrap",
    "kdop:k=26,test=wrap",
    "obb",
    "bsp",
    "kdop:k=6,refine=1",
    "obb:refine=1",
    "kdop:k=6,refine=wedge",
];

/// One configuration per structure crate and plane test, and the refined
/// 6-DOP: what the costly classes run through where all of [`ALL`] would cost
/// too much (the interior's EEE and EEEn in the tests; table 3 of `cargo xtask
/// compare` adds `obb:refine=1`).
pub const PER_CRATE: &[&str] = &[
    "brute",
    "voxel:res=30",
    "octree",
    "kdop:k=6",
    "kdop:k=26",
    "kdop:k=26,test=wrap",
    "obb",
    "bsp",
    "kdop:k=6,refine=1",
    "kdop:k=6,refine=wedge",
];

/// Expands a comma-free list: `all` gives [`ALL`], anything else itself.
pub fn expand(spec: &str) -> Vec<String> {
    if spec == "all" { ALL.iter().map(|s| s.to_string()).collect() } else { vec![spec.to_string()] }
}

fn kv(spec: &str) -> Result<(String, Vec<(String, String)>), String> {
    let (name, rest) = spec.split_once(':').unwrap_or((spec, ""));
    let mut out = Vec::new();
    for part in rest.split(',').filter(|p| !p.is_empty()) {
        let (k, v) = part.split_once('=').ok_or_else(|| format!("`{part}` in `{spec}` is not key=value"))?;
        out.push((k.trim().to_string(), v.trim().to_string()));
    }
    Ok((name.to_string(), out))
}

/// A structure's own parameters from the pairs of `spec` (`refine` taken
/// out): parsed and validated by the structure crate's `FromStr`.
fn own_params<P: std::str::FromStr<Err = penumbra_accel::ParamError>>(
    spec: &str,
    params: &[(String, String)],
) -> Result<P, String> {
    let text: Vec<String> = params.iter().map(|(k, v)| format!("{k}={v}")).collect();
    text.join(",").parse().map_err(|e| format!("`{spec}`: {e}"))
}

/// Builds the structure named by `spec` over `tris`. Every structure also
/// takes `refine=1`: a conservative floating-point test of each returned
/// triangle against the query ([`penumbra_accel::Refined`]), or
/// `refine=wedge`: the same for wedge queries only
/// ([`penumbra_accel::Refined::wedges_only`]).
pub fn build(spec: &str, tris: &[[DVec3; 3]]) -> Result<Box<dyn Accelerator>, String> {
    let (name, mut params) = kv(spec)?;
    enum Refine {
        No,
        All,
        Wedges,
    }
    let mut refine = Refine::No;
    if let Some(i) = params.iter().position(|(k, _)| k == "refine") {
        refine = match params.remove(i).1.as_str() {
            "1" | "true" => Refine::All,
            "0" | "false" => Refine::No,
            "wedge" => Refine::Wedges,
            v => return Err(format!("`{spec}`: refine must be 0, 1 or wedge, got `{v}`")),
        };
    }
    macro_rules! wrap {
        ($e:expr) => {{
            let a = $e;
            match refine {
                Refine::No => Box::new(a) as Box<dyn Accelerator>,
                Refine::All => Box::new(Refined::new(a, tris)),
                Refine::Wedges => Box::new(Refined::wedges_only(a, tris)),
            }
        }};
    }
    let unknown = |k: &str| Err(format!("`{spec}`: unknown parameter `{k}` for `{name}`"));
    Ok(match name.as_str() {
        "brute" => {
            if let Some((k, _)) = params.first() {
                return unknown(k);
            }
            wrap!(BruteForce::build(tris))
        }
        "voxel" => wrap!(VoxelGrid::build(tris, own_params(spec, &params)?)),
        "octree" => wrap!(Octree::build(tris, own_params(spec, &params)?)),
        "kdop" => wrap!(KdopBvh::build(tris, own_params(spec, &params)?)),
        "obb" => wrap!(ObbTree::build(tris, own_params(spec, &params)?)),
        "bsp" => {
            if let Some((k, _)) = params.first() {
                return unknown(k);
            }
            wrap!(BspTree::build(tris))
        }
        _ => {
            return Err(format!("unknown accelerator `{name}` (available: brute, voxel, octree, kdop, obb, bsp, all)"));
        }
    })
}
