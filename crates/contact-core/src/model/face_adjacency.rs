//! Which faces of a surface share an edge: the graph over which a χ²-thick solution set grows from its
//! best point (see `estimator::thick_set`). Built once with the surface; a face's neighbours are a slice of
//! one array (compressed rows), so walking the graph allocates nothing.

use std::collections::HashMap;

/// Edge neighbours of every face, in compressed rows: face f's neighbours are
/// `neighbours[offsets[f]..offsets[f + 1]]`. A manifold interior edge gives one neighbour; an edge shared by
/// more faces (stacked CAD shells) links all of them; a boundary edge none.
#[derive(Clone, Debug, Default)]
pub(crate) struct FaceAdjacency {
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
}

impl FaceAdjacency {
    /// From the welded vertex indices of each face (faces sharing an edge share its two vertex indices).
    pub fn build(faces: &[[u32; 3]]) -> Self {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_sharing_an_edge_are_neighbours_and_a_shared_vertex_is_not_enough() {
        // Two triangles on the square 0-1-2-3, a third touching vertex 2 only, a fourth on edge 1-2 too.
        let faces = [[0, 1, 2], [0, 2, 3], [2, 4, 5], [1, 6, 2]];
        let graph = FaceAdjacency::build(&faces);
        assert_eq!(graph.neighbours(0), &[1, 3]);
        assert_eq!(graph.neighbours(1), &[0]);
        assert!(graph.neighbours(2).is_empty());
        assert_eq!(graph.neighbours(3), &[0]);
        assert!(graph.neighbours(4).is_empty());
    }

    #[test]
    fn an_edge_of_three_faces_links_all_three() {
        let faces = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        let graph = FaceAdjacency::build(&faces);
        assert_eq!(graph.neighbours(0), &[1, 2]);
        assert_eq!(graph.neighbours(1), &[0, 2]);
        assert_eq!(graph.neighbours(2), &[0, 1]);
    }
}
