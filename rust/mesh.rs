//! Triangle meshes: positions, triangles, vertex normals, and the materials
//! each triangle uses. Built from arrays (validated here) or from OBJ files
//! (`obj.rs`) and procedural shapes (`shapes.rs`).

use crate::light::Material;
use crate::normals::{crease_split, usable, vertex_normals};
use glam::Vec3;

/// The largest coordinate magnitude accepted, so that squared lengths and
/// cross products stay finite in f32 (1e18^2 = 1e36 < f32::MAX).
pub const MAX_COORDINATE: f32 = 1e18;

#[derive(Clone, Debug)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub indices: Vec<[u32; 3]>,
    /// The normals the caller or file gave, unit length or ZERO where unusable.
    pub given_normals: Option<Vec<Vec3>>,
    /// The normals shading uses: the given ones, else averaged (normals.rs).
    /// `Vec3::ZERO` marks a vertex that falls back to its face normal.
    pub normals: Vec<Vec3>,
    /// Per-vertex colours (linear RGB, non-negative), where the caller or
    /// file gave them: they multiply the material's `kd` and `ka` (README
    /// 'Vertex colours').
    pub colours: Option<Vec<Vec3>>,
    /// Per-vertex texture coordinates (u, v), OBJ's convention: v = 0 at the
    /// image's bottom; where given.
    pub uvs: Option<Vec<[f32; 2]>>,
    /// The crease angle the averaged normals were split at, if any.
    pub crease_angle: Option<f32>,
    /// One index into `materials` per triangle.
    pub material_ids: Vec<u32>,
    /// The mesh's own materials (from its MTL); empty means 'scene default'.
    pub materials: Vec<Material>,
    /// (centre, radius) of a sphere around the used vertices, computed once.
    sphere: (Vec3, f32),
    /// `is_closed`, computed on first use.
    closed: std::sync::OnceLock<bool>,
}

/// Why an array mesh is invalid; the caller adds the file name where there is one.
pub fn validate(positions: &[Vec3], indices: &[[u32; 3]], normals: Option<&[Vec3]>, colours: Option<&[Vec3]>, uvs: Option<&[[f32; 2]]>) -> Result<(), String> {
    if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(format!("vertex {i} has a non-finite coordinate {:?}", p.to_array()));
    }
    if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| p.abs().max_element() > MAX_COORDINATE) {
        return Err(format!("vertex {i} has a coordinate beyond +-{MAX_COORDINATE:e}: {:?}", p.to_array()));
    }
    let n = positions.len();
    if let Some((f, t)) = indices.iter().enumerate().find(|(_, t)| t.iter().any(|&v| v as usize >= n)) {
        return Err(format!("face {f} refers to vertex {} but there are only {n} vertices", t.iter().max().unwrap()));
    }
    if let Some(normals) = normals {
        if normals.len() != n {
            return Err(format!("{} normals given for {n} vertices", normals.len()));
        }
    }
    if let Some(colours) = colours {
        if colours.len() != n {
            return Err(format!("{} vertex colours given for {n} vertices", colours.len()));
        }
        if let Some((i, c)) = colours.iter().enumerate().find(|(_, c)| !c.is_finite() || c.min_element() < 0.0) {
            return Err(format!("vertex {i} has a colour {:?} that is not finite and non-negative", c.to_array()));
        }
    }
    if let Some(uvs) = uvs {
        if uvs.len() != n {
            return Err(format!("{} texture coordinates given for {n} vertices", uvs.len()));
        }
        if let Some((i, t)) = uvs.iter().enumerate().find(|(_, t)| !t[0].is_finite() || !t[1].is_finite()) {
            return Err(format!("vertex {i} has a non-finite texture coordinate {t:?}"));
        }
    }
    if indices.is_empty() {
        return Err("the mesh has no triangles to draw".into());
    }
    Ok(())
}

impl Mesh {
    /// A mesh from arrays, validated: finite positions, indices in range, at
    /// least one triangle, one normal per vertex if normals are given.
    /// Without normals, they are averaged, split at `crease_angle` degrees if given.
    pub fn new(positions: Vec<Vec3>, indices: Vec<[u32; 3]>, normals: Option<Vec<Vec3>>, crease_angle: Option<f32>) -> Result<Mesh, String> {
        Mesh::with_attributes(positions, indices, normals, Attributes::default(), crease_angle)
    }

    /// `new` with per-vertex colours (finite and non-negative) and texture
    /// coordinates (finite), one per position where given.
    pub fn with_attributes(positions: Vec<Vec3>, indices: Vec<[u32; 3]>, normals: Option<Vec<Vec3>>, attributes: Attributes, crease_angle: Option<f32>) -> Result<Mesh, String> {
        let Attributes { mut colours, mut uvs } = attributes;
        validate(&positions, &indices, normals.as_deref(), colours.as_deref(), uvs.as_deref())?;
        if let Some(a) = crease_angle {
            if !(a.is_finite() && (0.0..=180.0).contains(&a)) {
                return Err(format!("crease angle must be in [0, 180] degrees, got {a}"));
            }
        }
        let n_tris = indices.len();
        let (positions, indices, given, normals, crease) = match (normals, crease_angle) {
            (Some(given), _) => {
                let given: Vec<Vec3> = given.into_iter().map(usable).collect();
                (positions, indices, Some(given.clone()), given, None)
            }
            (None, Some(a)) => {
                let (p, t, n) = crease_split(&positions, &indices, a);
                // Split vertices keep their original's colour and texture coordinates.
                colours = colours.map(|c| split_attribute(&c, &t, &indices, p.len()));
                uvs = uvs.map(|c| split_attribute(&c, &t, &indices, p.len()));
                (p, t, None, n, Some(a))
            }
            (None, None) => {
                let n = vertex_normals(&positions, &indices);
                (positions, indices, None, n, None)
            }
        };
        let sphere = sphere_of(&positions, &indices);
        Ok(Mesh {
            positions,
            indices,
            given_normals: given,
            normals,
            colours,
            uvs,
            crease_angle: crease,
            material_ids: vec![0; n_tris],
            materials: Vec::new(),
            sphere,
            closed: std::sync::OnceLock::new(),
        })
    }

    /// Attach materials and per-triangle material ids (validated).
    pub fn with_materials(mut self, materials: Vec<Material>, material_ids: Vec<u32>) -> Result<Mesh, String> {
        if material_ids.len() != self.indices.len() {
            return Err(format!("{} material ids for {} triangles", material_ids.len(), self.indices.len()));
        }
        if let Some((f, m)) = material_ids.iter().enumerate().find(|(_, &m)| m as usize >= materials.len().max(1)) {
            return Err(format!("face {f} uses material {m} but there are only {} materials", materials.len()));
        }
        self.materials = materials;
        self.material_ids = material_ids;
        Ok(self)
    }

    /// Axis-aligned bounds (min, max) of the vertices that triangles use.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds(&self.positions, &self.indices)
    }

    /// Whether the mesh is a closed surface wound outwards: with vertices
    /// at the same position taken as one (OBJ's split vertices), every edge
    /// is shared by exactly two triangles, which run along it in opposite
    /// directions, and the enclosed volume is positive (counter-clockwise
    /// seen from outside). From a viewpoint outside such a surface every
    /// back face lies behind a front face, so it can be culled with no change
    /// to the image (render.rs). Triangles with a repeated vertex are left
    /// out (they have no area). Computed once, by sorting the edges.
    pub fn is_closed(&self) -> bool {
        *self.closed.get_or_init(|| closed_surface(&self.positions, &self.indices))
    }

    /// A sphere around the used vertices: the bounds' centre and the largest
    /// distance from it.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        self.sphere
    }
}

/// The optional per-vertex attributes of `Mesh::with_attributes`.
#[derive(Clone, Debug, Default)]
pub struct Attributes {
    pub colours: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<[f32; 2]>>,
}

/// A per-vertex attribute carried over to the vertices `crease_split` made:
/// each corner's new vertex takes its old vertex's value.
fn split_attribute<T: Copy + Default>(values: &[T], new: &[[u32; 3]], old: &[[u32; 3]], n: usize) -> Vec<T> {
    let mut out = vec![T::default(); n];
    for (a, b) in new.iter().zip(old) {
        for k in 0..3 {
            out[a[k] as usize] = values[b[k] as usize];
        }
    }
    out
}

fn bounds(positions: &[Vec3], indices: &[[u32; 3]]) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for &v in indices.iter().flatten() {
        let p = positions[v as usize];
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (lo, hi)
}

/// `Mesh::is_closed` for any positions and triangles.
fn closed_surface(positions: &[Vec3], indices: &[[u32; 3]]) -> bool {
    // The edge keys below hold two ids in 63 bits; beyond that, say 'not closed' (draw everything).
    if positions.len() >= 1 << 31 {
        return false;
    }
    // One id per distinct position (bit for bit): sort the vertices by position.
    let key = |p: Vec3| p.to_array().map(f32::to_bits);
    let mut order: Vec<u32> = (0..positions.len() as u32).collect();
    order.sort_unstable_by_key(|&i| key(positions[i as usize]));
    let mut weld = vec![0u32; positions.len()];
    for (k, w) in order.windows(2).enumerate() {
        let same = key(positions[w[0] as usize]) == key(positions[w[1] as usize]);
        weld[w[1] as usize] = if same { weld[w[0] as usize] } else { k as u32 + 1 };
    }
    // Each edge as (low id, high id, direction), sorted: every (low, high) must come
    // exactly twice, once each way. The triangles' connected parts (union-find
    // over the ids) must each enclose a positive volume: a part wound inwards
    // shows its back faces from outside.
    let mut edges = Vec::with_capacity(3 * indices.len());
    let mut parent: Vec<u32> = (0..positions.len() as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    // The triangles in welded ids, those with a repeated id left out: walked
    // twice rather than kept (12 bytes a triangle, 60 MB for 5 million).
    let welded = || indices.iter().map(|t| t.map(|i| weld[i as usize])).filter(|w| w[0] != w[1] && w[1] != w[2] && w[2] != w[0]);
    for w in welded() {
        for k in 0..3 {
            let (a, b) = (w[k], w[(k + 1) % 3]);
            edges.push(((a.min(b) as u64) << 33) | ((a.max(b) as u64) << 1) | (a > b) as u64);
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
    }
    edges.sort_unstable();
    let manifold = !edges.is_empty() && edges.len() % 2 == 0 && edges.chunks_exact(2).all(|e| e[0] >> 1 == e[1] >> 1 && e[0] & 1 == 0 && e[1] & 1 == 1);
    if !manifold {
        return false;
    }
    // Six times each part's signed volume, by the divergence theorem, about
    // its root's vertex (welded id r is the vertex `order[r]`): any point
    // gives a closed part's volume, and a vertex of the part keeps the
    // products' magnitudes those of the part's own size.
    let mut volume = vec![0.0f64; positions.len()];
    let mut has_faces = vec![false; positions.len()];
    let at = |i: u32| positions[order[i as usize] as usize].as_dvec3();
    for w in welded() {
        let r = root(&mut parent, w[0]);
        let [p0, p1, p2] = w.map(|i| at(i) - at(r));
        volume[r as usize] += p0.dot(p1.cross(p2));
        has_faces[r as usize] = true;
    }
    has_faces.iter().zip(&volume).all(|(&part, v)| !part || *v > 0.0)
}

/// The bounding sphere of `Mesh::bounding_sphere` for any positions (posed meshes').
pub fn sphere_of(positions: &[Vec3], indices: &[[u32; 3]]) -> (Vec3, f32) {
    let (lo, hi) = bounds(positions, indices);
    let c = (lo + hi) * 0.5;
    let r = indices.iter().flatten().map(|&v| (positions[v as usize] - c).length()).fold(0.0f32, f32::max);
    (c, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_surfaces_are_told_from_open_and_inward_ones() {
        use crate::shapes::{cube, plane, torus, uv_sphere};
        // The cube's faces have vertices of their own (split at its edges): welded by position.
        for m in [uv_sphere(1.0, 12, 6).unwrap(), torus(1.0, 0.3, 12, 8).unwrap(), cube(1.0).unwrap()] {
            assert!(m.is_closed());
            let open = Mesh::new(m.positions.clone(), m.indices[1..].to_vec(), None, None).unwrap();
            assert!(!open.is_closed(), "a face missing");
            let inward = Mesh::new(m.positions.clone(), m.indices.iter().map(|t| [t[0], t[2], t[1]]).collect(), None, None).unwrap();
            assert!(!inward.is_closed(), "wound inwards");
            // A second, inward-wound copy beside it: each edge still pairs up, but that part shows its back.
            let n = m.positions.len() as u32;
            let mut p = m.positions.clone();
            p.extend(m.positions.iter().map(|v| *v * 0.5 + Vec3::X * 5.0));
            let mut t = m.indices.clone();
            t.extend(m.indices.iter().map(|t| [t[0] + n, t[2] + n, t[1] + n]));
            assert!(!Mesh::new(p, t, None, None).unwrap().is_closed(), "an inward part");
        }
        assert!(!plane(1.0, 4).unwrap().is_closed());
        // One face doubled: an edge used four times.
        let s = uv_sphere(1.0, 12, 6).unwrap();
        let mut t = s.indices.clone();
        t.push(t[0]);
        t.push([t[0][0], t[0][2], t[0][1]]);
        assert!(!Mesh::new(s.positions.clone(), t, None, None).unwrap().is_closed());
    }

    #[test]
    fn invalid_arrays_name_the_vertex_or_face() {
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, f32::NAN, 0.0)];
        assert!(Mesh::new(p, vec![[0, 1, 2]], None, None).unwrap_err().contains("vertex 2"));
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        assert!(Mesh::new(p.clone(), vec![[0, 1, 3]], None, None).unwrap_err().contains("face 0"));
        assert!(Mesh::new(p.clone(), vec![], None, None).unwrap_err().contains("no triangles"));
        let big = vec![Vec3::ZERO, Vec3::X, Vec3::splat(1e30)];
        assert!(Mesh::new(big, vec![[0, 1, 2]], None, None).is_err());
        assert!(Mesh::new(p.clone(), vec![[0, 1, 2]], Some(vec![Vec3::Z; 2]), None).is_err());
        let colours = |c: Vec<Vec3>| Attributes { colours: Some(c), uvs: None };
        assert!(Mesh::with_attributes(p.clone(), vec![[0, 1, 2]], None, colours(vec![Vec3::ONE; 2]), None).unwrap_err().contains("2 vertex colours"));
        assert!(Mesh::with_attributes(p.clone(), vec![[0, 1, 2]], None, colours(vec![Vec3::ONE, Vec3::NEG_ONE, Vec3::ONE]), None).unwrap_err().contains("vertex 1 has a colour"));
        let uvs = Attributes { colours: None, uvs: Some(vec![[0.0, 0.0], [f32::NAN, 0.0], [0.0, 1.0]]) };
        assert!(Mesh::with_attributes(p, vec![[0, 1, 2]], None, uvs, None).unwrap_err().contains("vertex 1 has a non-finite texture coordinate"));
    }

    #[test]
    fn crease_split_vertices_keep_their_colour_and_texture_coordinates() {
        // Two faces of a cube corner at 90 degrees: split at 30, the shared vertices are duplicated.
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        let c = vec![Vec3::X, Vec3::Y, Vec3::Z, Vec3::ONE];
        let uvs: Vec<[f32; 2]> = (0..4).map(|i| [i as f32, 0.5]).collect();
        let m = Mesh::with_attributes(p, vec![[0, 1, 2], [0, 3, 1]], None, Attributes { colours: Some(c.clone()), uvs: Some(uvs.clone()) }, Some(30.0)).unwrap();
        assert!(m.positions.len() > 4);
        let colours = m.colours.as_ref().unwrap();
        for (i, q) in m.positions.iter().enumerate() {
            let original = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z].iter().position(|o| o == q).unwrap();
            assert_eq!(colours[i], c[original]);
            assert_eq!(m.uvs.as_ref().unwrap()[i], uvs[original]);
        }
    }
}
