//! What a grid cell can hold, directions, positions and the combine recipes.

use serde::{Deserialize, Serialize};

/// Side length of the square grid (border walls included).
pub const SIZE: usize = 10;
/// Number of cells of the grid.
pub const CELLS: usize = SIZE * SIZE;
/// Most movable obstacles (trees + stones) a layout may hold.
pub const MAX_OBSTACLES: usize = 16;

/// The content of one grid cell. The agent itself is not a cell content: it
/// stands on an [`Cell::Empty`] cell and is tracked separately.
///
/// The discriminant minus one is the object's channel in the observation's
/// one-hot view (`Empty` has no channel: an empty cell is the zero vector).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Cell {
    /// Free floor.
    Empty = 0,
    /// Fixed wall (the border and interior wall segments). Also what the view
    /// shows outside the grid.
    Wall = 1,
    /// Tree: a movable obstacle (moved only by the environment generator).
    Tree = 2,
    /// Stone: a movable obstacle (moved only by the environment generator).
    Stone = 3,
    /// Wood: pickable; wood placed on metal makes an axe.
    Wood = 4,
    /// Metal: fixed (too heavy to pick up); the anvil of the axe recipe.
    Metal = 5,
    /// Axe: pickable; an axe placed on the deer hunts it (→ food).
    Axe = 6,
    /// Deer: moves at random on its own; hunted with an axe.
    Deer = 7,
    /// Food: eaten (removed) by the pick-up action.
    Food = 8,
    /// Predator: chases the agent (scavenging); catching it ends the episode.
    Predator = 9,
    /// Lettuce: pickable; lettuce placed on a tomato makes a salad.
    Lettuce = 10,
    /// Tomato: fixed (a rooted tomato plant); the base of the salad recipe.
    Tomato = 11,
    /// Salad: pickable; a salad placed on the plate is delivered.
    Salad = 12,
    /// Plate: fixed; where the salad is delivered.
    Plate = 13,
}

/// Number of one-hot channels of one view cell (every [`Cell`] but `Empty`).
pub const VIEW_CHANNELS: usize = 13;

impl Cell {
    /// All cell kinds, in discriminant order.
    pub const ALL: [Cell; 14] = [
        Cell::Empty,
        Cell::Wall,
        Cell::Tree,
        Cell::Stone,
        Cell::Wood,
        Cell::Metal,
        Cell::Axe,
        Cell::Deer,
        Cell::Food,
        Cell::Predator,
        Cell::Lettuce,
        Cell::Tomato,
        Cell::Salad,
        Cell::Plate,
    ];

    /// Whether the agent can carry it (`Food` is eaten instead of carried).
    pub const fn pickable(self) -> bool {
        matches!(self, Cell::Wood | Cell::Axe | Cell::Lettuce | Cell::Salad)
    }

    /// Whether an environment-generator action may move it.
    pub const fn movable_obstacle(self) -> bool {
        matches!(self, Cell::Tree | Cell::Stone)
    }

    /// Lower-case English name.
    pub const fn name(self) -> &'static str {
        match self {
            Cell::Empty => "empty",
            Cell::Wall => "wall",
            Cell::Tree => "tree",
            Cell::Stone => "stone",
            Cell::Wood => "wood",
            Cell::Metal => "metal",
            Cell::Axe => "axe",
            Cell::Deer => "deer",
            Cell::Food => "food",
            Cell::Predator => "predator",
            Cell::Lettuce => "lettuce",
            Cell::Tomato => "tomato",
            Cell::Salad => "salad",
            Cell::Plate => "plate",
        }
    }

    /// The one- or two-letter glyph used by the renderer and the terminal.
    pub const fn glyph(self) -> &'static str {
        match self {
            Cell::Empty => ".",
            Cell::Wall => "#",
            Cell::Tree => "T",
            Cell::Stone => "S",
            Cell::Wood => "W",
            Cell::Metal => "M",
            Cell::Axe => "A",
            Cell::Deer => "D",
            Cell::Food => "F",
            Cell::Predator => "P",
            Cell::Lettuce => "L",
            Cell::Tomato => "O",
            Cell::Salad => "Sa",
            Cell::Plate => "Pl",
        }
    }

    /// Observation channel of a non-empty cell.
    pub const fn channel(self) -> Option<usize> {
        match self {
            Cell::Empty => None,
            c => Some(c as usize - 1),
        }
    }
}

/// What placing the carried object `carried` onto a cell holding `target`
/// produces (the result replaces `target`; the inventory empties). `None`: no
/// recipe, the place action is a no-op.
///
/// The recipes (directional: the carried object goes onto the target):
/// - wood + metal → axe
/// - axe + deer → food (the deer is hunted)
/// - lettuce + tomato → salad
/// - salad + plate → plate (the salad is delivered and disappears)
pub const fn recipe(carried: Cell, target: Cell) -> Option<Cell> {
    match (carried, target) {
        (Cell::Wood, Cell::Metal) => Some(Cell::Axe),
        (Cell::Axe, Cell::Deer) => Some(Cell::Food),
        (Cell::Lettuce, Cell::Tomato) => Some(Cell::Salad),
        (Cell::Salad, Cell::Plate) => Some(Cell::Plate),
        _ => None,
    }
}

/// A cardinal direction. North is +y (world coordinates, y up).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Dir {
    /// −x.
    West = 0,
    /// +x.
    East = 1,
    /// +y.
    North = 2,
    /// −y.
    South = 3,
}

impl Dir {
    /// All four, in action order.
    pub const ALL: [Dir; 4] = [Dir::West, Dir::East, Dir::North, Dir::South];

    /// Offset `(dx, dy)`.
    pub const fn delta(self) -> (i32, i32) {
        match self {
            Dir::West => (-1, 0),
            Dir::East => (1, 0),
            Dir::North => (0, 1),
            Dir::South => (0, -1),
        }
    }

    /// Offset of the flat cell index (`y * SIZE + x`).
    pub const fn index_delta(self) -> isize {
        match self {
            Dir::West => -1,
            Dir::East => 1,
            Dir::North => SIZE as isize,
            Dir::South => -(SIZE as isize),
        }
    }

    /// Name (`"west"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Dir::West => "west",
            Dir::East => "east",
            Dir::North => "north",
            Dir::South => "south",
        }
    }
}

/// A cell position; `x` = column (west → east), `y` = row (south → north).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Pos {
    /// Column `0..SIZE`.
    pub x: u8,
    /// Row `0..SIZE`.
    pub y: u8,
}

impl Pos {
    /// A position (asserted inside the grid).
    pub const fn new(x: u8, y: u8) -> Self {
        assert!((x as usize) < SIZE && (y as usize) < SIZE);
        Pos { x, y }
    }

    /// Flat index `y * SIZE + x`.
    pub const fn index(self) -> usize {
        self.y as usize * SIZE + self.x as usize
    }

    /// Position of a flat index.
    pub const fn from_index(i: usize) -> Self {
        Pos {
            x: (i % SIZE) as u8,
            y: (i / SIZE) as u8,
        }
    }

    /// The neighbour in direction `d`, if inside the grid.
    pub fn step(self, d: Dir) -> Option<Pos> {
        let (dx, dy) = d.delta();
        let x = self.x as i32 + dx;
        let y = self.y as i32 + dy;
        ((0..SIZE as i32).contains(&x) && (0..SIZE as i32).contains(&y))
            .then(|| Pos::new(x as u8, y as u8))
    }

    /// Manhattan distance.
    pub fn manhattan(self, o: Pos) -> u32 {
        self.x.abs_diff(o.x) as u32 + self.y.abs_diff(o.y) as u32
    }

    /// Whether the cell is inside the border walls.
    pub const fn interior(self) -> bool {
        self.x >= 1 && self.y >= 1 && (self.x as usize) < SIZE - 1 && (self.y as usize) < SIZE - 1
    }
}
