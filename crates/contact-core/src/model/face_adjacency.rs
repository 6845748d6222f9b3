//! Which faces of a surface share an edge: the graph over which a χ²-thick solution set grows from its
//! best point (see `estimator::thick_set`). Built once with the surface; a face's neighbours are a slice of
//! one array (compressed rows), so walking the graph allocates nothing.
//!
//! CAD exports are often not conforming, and their meshes then come apart along seams that are no
//! boundary of the body: a long face's edge meets smaller faces whose vertices lie on it (T-junctions), two
//! shells meet along a seam whose vertices are a fraction of a millimetre apart and were never welded, a fan
//! of slivers lost the faces between them to the internal-face test. By shared edges alone the faces along
//! such a seam have no neighbour across it, and a walk never crosses it (issue 17: on the UR10e's
//! full-resolution link 4, an 11 cm sliver of an end cap, touching the cap's other faces at one vertex and
//! the tube's 0.2 mm away, held the true contact and was no member of a set holding every face around it).
//! So the edges no two faces share are seams to close: a vertex of such an edge that lies within
//! [`SEAM_GAP_REL`] of another such edge makes their faces neighbours.

use std::collections::HashMap;

use parry3d_f64::math::Vector as GVec;

/// Distance between the edges of a seam, relative to the mesh's bounding-box diagonal: 0.6 mm on a 0.3 m
/// link, below what a touch resolves and well above float32's placement of a T-junction's vertex.
const SEAM_GAP_REL: f64 = 2e-3;

/// Edge neighbours of every face, in compressed rows: face f's neighbours are
/// `neighbours[offsets[f]..offsets[f + 1]]`. A manifold interior edge gives one neighbour; an edge shared by
/// more faces (stacked CAD shells) links all of them; an edge of one face only links the faces of such edges
/// that come within the seam gap of it (module docs); a boundary edge far from any other, none.
#[derive(Clone, Debug, Default)]
pub(crate) struct FaceAdjacency {
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
}

impl FaceAdjacency {
    /// From the welded vertex indices of each face (faces sharing an edge share its two vertex indices) and
    /// the vertices' positions.
    pub fn build(faces: &[[u32; 3]], positions: &[GVec]) -> Self {
        let mut by_edge: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for (f, tri) in faces.iter().enumerate() {
            for (a, b) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
                by_edge
                    .entry((a.min(b), a.max(b)))
                    .or_default()
                    .push(f as u32);
            }
        }
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); faces.len()];
        for sharing in by_edge.values() {
            for &f in sharing {
                lists[f as usize].extend(sharing.iter().copied().filter(|&g| g != f));
            }
        }
        let lone: Vec<(u32, u32, u32)> = by_edge
            .iter()
            .filter(|(_, sharing)| sharing.len() == 1)
            .map(|(&(a, b), sharing)| (sharing[0], a, b))
            .collect();
        close_seams(&lone, positions, &mut lists);
        let mut offsets = Vec::with_capacity(faces.len() + 1);
        let mut neighbours = Vec::new();
        offsets.push(0);
        for mut list in lists {
            list.sort_unstable();
            list.dedup();
            neighbours.extend(list);
            offsets.push(neighbours.len() as u32);
        }
        Self {
            offsets,
            neighbours,
        }
    }

    /// The faces sharing an edge with `face`; empty for a face index out of range.
    pub fn neighbours(&self, face: usize) -> &[u32] {
        match (self.offsets.get(face), self.offsets.get(face + 1)) {
            (Some(&start), Some(&end)) => &self.neighbours[start as usize..end as usize],
            _ => &[],
        }
    }
}

/// Links the face of each lone edge (face, a, b) with the faces of the lone edges that have a vertex within
/// [`SEAM_GAP_REL`] of the mesh's diagonal from it (both ways). The lone edges' vertices are binned on a grid
/// of about their mean length (at least twice the gap), and an edge visits the cells around points a cell
/// apart along it: every vertex within the gap of the edge lies within a cell of one of those points, so in
/// a neighbouring cell, and a long edge visits cells along itself rather than across its bounding box.
fn close_seams(lone: &[(u32, u32, u32)], positions: &[GVec], lists: &mut [Vec<u32>]) {
    if lone.is_empty() {
        return;
    }
    let (mut mins, mut maxs) = (GVec::splat(f64::INFINITY), GVec::splat(f64::NEG_INFINITY));
    for p in positions {
        mins = mins.min(*p);
        maxs = maxs.max(*p);
    }
    let diagonal = (maxs - mins).length();
    let gap = SEAM_GAP_REL * diagonal;
    let mean = lone
        .iter()
        .map(|&(_, a, b)| positions[a as usize].distance(positions[b as usize]))
        .sum::<f64>()
        / lone.len() as f64;
    let cell = mean.max(2.0 * gap);
    if !(cell > 0.0 && cell.is_finite()) {
        return;
    }
    let key = |p: GVec| ((p - mins) / cell).floor().as_i64vec3().to_array();
    // The faces of the lone edges at each of their vertices.
    let mut at_vertex: HashMap<u32, Vec<u32>> = HashMap::new();
    for &(f, a, b) in lone {
        at_vertex.entry(a).or_default().push(f);
        at_vertex.entry(b).or_default().push(f);
    }
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for &v in at_vertex.keys() {
        grid.entry(key(positions[v as usize])).or_default().push(v);
    }
    let mut visited: Vec<[i64; 3]> = Vec::new();
    for &(f, a, b) in lone {
        let (pa, pb) = (positions[a as usize], positions[b as usize]);
        let along = pb - pa;
        let length_sq = along.length_squared();
        let steps = (along.length() / cell).ceil() as usize;
        visited.clear();
        for step in 0..=steps {
            let centre = key(pa + along * (step as f64 / steps.max(1) as f64));
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let at = [centre[0] + dx, centre[1] + dy, centre[2] + dz];
                        // Points along the edge are at most a cell apart, so a cell recurs only among
                        // the last three points' neighbourhoods (a repeat would only repeat links).
                        if visited.iter().rev().take(81).any(|c| *c == at) {
                            continue;
                        }
                        visited.push(at);
                        for &v in grid.get(&at).into_iter().flatten() {
                            let p = positions[v as usize];
                            let t = if length_sq > 0.0 {
                                ((p - pa).dot(along) / length_sq).clamp(0.0, 1.0)
                            } else {
                                0.0
                            };
                            if (pa + along * t).distance(p) > gap {
                                continue;
                            }
                            for &g in &at_vertex[&v] {
                                if g != f {
                                    lists[f as usize].push(g);
                                    lists[g as usize].push(f);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(xyz: &[[f64; 3]]) -> Vec<GVec> {
        xyz.iter().map(|&[x, y, z]| GVec::new(x, y, z)).collect()
    }

    #[test]
    fn faces_sharing_an_edge_are_neighbours() {
        // Two triangles on the square 0-1-2-3, a third on edge 1-2 too. (Faces 1 and 2 also meet at vertex 2,
        // where both have edges no other face shares: the seam rule links them.)
        let faces = [[0, 1, 2], [0, 2, 3], [1, 6, 2]];
        let positions = points(&[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [2.0, 2.0, 0.0],
            [1.0, 2.0, 0.0],
            [2.0, 0.5, 0.0],
        ]);
        let graph = FaceAdjacency::build(&faces, &positions);
        assert_eq!(graph.neighbours(0), &[1, 2]);
        assert_eq!(graph.neighbours(1), &[0, 2]);
        assert_eq!(graph.neighbours(2), &[0, 1]);
        assert!(graph.neighbours(3).is_empty());
    }

    #[test]
    fn an_edge_of_three_faces_links_all_three() {
        let faces = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        let positions = points(&[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -1.0, 0.0],
            [0.5, 0.0, 1.0],
        ]);
        let graph = FaceAdjacency::build(&faces, &positions);
        assert_eq!(graph.neighbours(0), &[1, 2]);
        assert_eq!(graph.neighbours(1), &[0, 2]);
        assert_eq!(graph.neighbours(2), &[0, 1]);
    }

    /// A big triangle over the edge 0–1 and, below it, three small ones whose vertex 3 lies at `junction`.
    fn t_junction(junction: [f64; 3]) -> FaceAdjacency {
        let faces = [[0, 1, 2], [0, 4, 3], [3, 5, 1], [3, 4, 5]];
        let positions = points(&[
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 2.0, 0.0],
            junction,
            [0.5, -1.0, 0.0],
            [1.5, -1.0, 0.0],
        ]);
        FaceAdjacency::build(&faces, &positions)
    }

    #[test]
    fn a_vertex_on_a_lone_edge_links_the_faces_at_it_with_the_edge_s_face() {
        let graph = t_junction([1.0, 0.0, 0.0]);
        // The big face meets the two small faces whose edges run along its own; the third touches the
        // junction only through edges it shares with them. (Faces 1 and 2 meet at vertex 3 through their
        // lone edges along the big face's, so they are linked as well.)
        assert_eq!(graph.neighbours(0), &[1, 2]);
        assert_eq!(graph.neighbours(1), &[0, 2, 3]);
        assert_eq!(graph.neighbours(2), &[0, 1, 3]);
        assert_eq!(graph.neighbours(3), &[1, 2]);
    }

    #[test]
    fn an_unwelded_seam_is_closed_within_the_gap_and_not_beyond() {
        // Two squares of two faces each, side by side along x = 1, their seam's vertices `gap` apart.
        let square = |x0: f64| {
            [
                [x0, 0.0, 0.0],
                [x0 + 1.0, 0.0, 0.0],
                [x0 + 1.0, 1.0, 0.0],
                [x0, 1.0, 0.0],
            ]
        };
        let graph = |gap: f64| {
            let positions = points(&[square(0.0), square(1.0 + gap)].concat());
            FaceAdjacency::build(&[[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], &positions)
        };
        // 0.2 mm on a 2 m mesh (a 4 mm gap is allowed there): the seam's faces 0 and 2 are neighbours.
        let closed = graph(2e-4);
        // Face 0 holds the seam's lower corner and its edge, face 1 its upper corner: each meets the faces
        // across the seam at the corners it holds.
        assert_eq!(closed.neighbours(0), &[1, 2, 3]);
        assert_eq!(closed.neighbours(1), &[0, 3]);
        assert_eq!(closed.neighbours(2), &[0, 3]);
        // 1 cm apart, the squares stay apart.
        let open = graph(1e-2);
        assert_eq!(open.neighbours(0), &[1]);
        assert_eq!(open.neighbours(2), &[3]);
    }

    #[test]
    fn faces_meeting_at_a_vertex_of_their_lone_edges_are_neighbours() {
        // A fan whose middle face is gone: its outer faces share only the apex, and the edges there are lone.
        let positions = points(&[
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [-0.5, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ]);
        let graph = FaceAdjacency::build(&[[0, 1, 2], [0, 3, 4]], &positions);
        assert_eq!(graph.neighbours(0), &[1]);
        assert_eq!(graph.neighbours(1), &[0]);
    }
}
