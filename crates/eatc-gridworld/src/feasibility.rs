//! The feasibility (connectivity) check of docs/DESIGN.md §5 and BFS helpers.
//!
//! A state is feasible when every object the task still needs (including the
//! goal object) has a 4-neighbour that the agent can walk to. Walking is over
//! empty cells; the deer's and the predator's cells count as walkable (they
//! move away), every other object blocks. Computed on 100-bit masks by
//! repeated dilation, so a check costs well under a microsecond.

use crate::cell::{Cell, Pos, CELLS, SIZE};
use crate::config::TaskKind;

const GRID_MASK: u128 = (1u128 << CELLS) - 1;

/// Bit mask of the cells holding one of `kinds`.
pub(crate) fn mask_of(grid: &[Cell; CELLS], pred: impl Fn(Cell) -> bool) -> u128 {
    let mut m = 0u128;
    for (i, c) in grid.iter().enumerate() {
        if pred(*c) {
            m |= 1u128 << i;
        }
    }
    m
}

/// Cells adjacent (4-neighbourhood) to any cell of `s`. Only valid for sets of
/// interior cells (no wrap-around across rows is possible then).
#[inline]
pub(crate) fn dilate(s: u128) -> u128 {
    (s | s << 1 | s >> 1 | s << SIZE | s >> SIZE) & GRID_MASK
}

/// Cells reachable from `from` through `passable` (which should contain `from`).
pub(crate) fn reach(from: Pos, passable: u128) -> u128 {
    let mut r = 1u128 << from.index();
    loop {
        let n = (dilate(r) & passable) | r;
        if n == r {
            return r;
        }
        r = n;
    }
}

/// Cells the agent may walk through for the connectivity check.
pub(crate) fn walkable(grid: &[Cell; CELLS]) -> u128 {
    mask_of(grid, |c| {
        matches!(c, Cell::Empty | Cell::Deer | Cell::Predator)
    })
}

/// Whether object kind `c` is needed by `kind`'s task.
pub(crate) const fn needed(kind: TaskKind, c: Cell) -> bool {
    match kind {
        TaskKind::Hunting => matches!(c, Cell::Wood | Cell::Metal | Cell::Axe | Cell::Deer),
        TaskKind::Scavenging => matches!(c, Cell::Food),
        TaskKind::Salad => matches!(c, Cell::Lettuce | Cell::Tomato | Cell::Salad | Cell::Plate),
    }
}

/// The connectivity check: from the agent, each needed object (and so the
/// goal object) has a reachable neighbour.
pub(crate) fn feasible(grid: &[Cell; CELLS], agent: Pos, kind: TaskKind) -> bool {
    let r = reach(agent, walkable(grid) | 1u128 << agent.index());
    let near = dilate(r);
    grid.iter()
        .enumerate()
        .all(|(i, c)| !needed(kind, *c) || near >> i & 1 == 1)
}

/// Breadth-first distances (in steps) from `from` over `passable` cells;
/// `u16::MAX` where unreachable.
pub(crate) fn distances(from: Pos, passable: u128) -> [u16; CELLS] {
    let mut dist = [u16::MAX; CELLS];
    let mut queue = [0u8; CELLS];
    let (mut head, mut tail) = (0, 1);
    queue[0] = from.index() as u8;
    dist[from.index()] = 0;
    while head < tail {
        let i = queue[head] as usize;
        head += 1;
        let p = Pos::from_index(i);
        for d in crate::cell::Dir::ALL {
            if let Some(n) = p.step(d) {
                let j = n.index();
                if dist[j] == u16::MAX && passable >> j & 1 == 1 {
                    dist[j] = dist[i] + 1;
                    queue[tail] = j as u8;
                    tail += 1;
                }
            }
        }
    }
    dist
}
