//! The six training maps of the thesis (Section 4.1, Figure 4), drawn by us from its descriptions.
//! They are data: text map files under `maps/`, compiled into the binary.

use super::{Map, read_map_str};
use crate::error::{Error, Result};

/// Name and text of each training map, in the thesis's order.
pub const TRAINING_MAPS: [(&str, &str); 6] = [
    ("empty", include_str!("../../maps/empty.txt")),
    ("messy_room", include_str!("../../maps/messy_room.txt")),
    ("office", include_str!("../../maps/office.txt")),
    ("passage", include_str!("../../maps/passage.txt")),
    ("museum", include_str!("../../maps/museum.txt")),
    ("maze", include_str!("../../maps/maze.txt")),
];

/// A built-in training map by name.
pub fn training_map(name: &str) -> Result<Map> {
    let (n, text) = TRAINING_MAPS
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| {
            let names: Vec<_> = TRAINING_MAPS.iter().map(|(n, _)| *n).collect();
            Error::Invalid(format!(
                "unknown map '{name}': expected one of {} or a map file",
                names.join(", ")
            ))
        })?;
    Ok(read_map_str(text, &format!("maps/{n}.txt"))?.with_name(*n))
}

/// All six training maps, in order.
pub fn training_maps() -> Vec<Map> {
    TRAINING_MAPS
        .iter()
        .map(|(n, _)| training_map(n).expect("built-in maps are checked by the tests"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Pos;

    #[test]
    fn every_training_map_is_a_walled_40_by_60_room_reachable_from_1_1() {
        for map in training_maps() {
            assert_eq!((map.rows(), map.cols()), (40, 60), "{}", map.name());
            for r in 0..40 {
                for c in 0..60 {
                    if r == 0 || c == 0 || r == 39 || c == 59 {
                        assert!(
                            map.is_obstacle(Pos::new(r, c)),
                            "{} border at ({r},{c})",
                            map.name()
                        );
                    }
                }
            }
            assert_eq!(map.start().unwrap(), Pos::new(1, 1), "{}", map.name());
            assert!(
                map.is_connected(),
                "{}: a free cell cannot be reached from the start",
                map.name()
            );
        }
    }

    const ROWS: usize = 40;
    const COLS: usize = 60;

    fn free(map: &Map, r: usize, c: usize) -> bool {
        !map.is_obstacle(Pos::new(r as u32, c as u32))
    }

    fn free_neighbours(map: &Map, r: usize, c: usize) -> usize {
        let x = map.perceive(Pos::new(r as u32, c as u32));
        x.bits().iter().filter(|&&blocked| !blocked).count()
    }

    fn all_free(map: &Map, r0: usize, c0: usize, h: usize, w: usize) -> bool {
        (r0..r0 + h).all(|r| (c0..c0 + w).all(|c| free(map, r, c)))
    }

    fn has_free_block(map: &Map, h: usize, w: usize) -> bool {
        (1..ROWS - h).any(|r| (1..COLS - w).any(|c| all_free(map, r, c, h, w)))
    }

    /// Breadth-first distances in moves from `from`, `None` where unreachable.
    fn distances(map: &Map, from: Pos) -> Vec<Option<usize>> {
        let mut dist = vec![None; ROWS * COLS];
        dist[map.index(from)] = Some(0);
        let mut queue = std::collections::VecDeque::from([map.index(from)]);
        while let Some(i) = queue.pop_front() {
            for a in crate::world::Action::MOVES {
                let j = map.step_index(i, a);
                if dist[j].is_none() {
                    dist[j] = Some(dist[i].unwrap() + 1);
                    queue.push_back(j);
                }
            }
        }
        dist
    }

    /// Sizes of the 4-connected groups of cells where `mask` holds.
    fn group_sizes(mask: &[bool]) -> Vec<usize> {
        groups(mask).into_iter().map(|g| g.len()).collect()
    }

    /// The 4-connected groups of cells where `mask` holds, as lists of `(row, col)`.
    fn groups(mask: &[bool]) -> Vec<Vec<(usize, usize)>> {
        let mut seen = vec![false; mask.len()];
        let mut out = Vec::new();
        for start in 0..mask.len() {
            if !mask[start] || seen[start] {
                continue;
            }
            seen[start] = true;
            let mut stack = vec![start];
            let mut cells = Vec::new();
            while let Some(i) = stack.pop() {
                let (r, c) = (i / COLS, i % COLS);
                cells.push((r, c));
                let mut near = Vec::new();
                if r > 0 {
                    near.push(i - COLS);
                }
                if r + 1 < ROWS {
                    near.push(i + COLS);
                }
                if c > 0 {
                    near.push(i - 1);
                }
                if c + 1 < COLS {
                    near.push(i + 1);
                }
                for j in near {
                    if mask[j] && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
            out.push(cells);
        }
        out
    }

    /// Obstacle cells of the interior (the border walls left out).
    fn interior_obstacles(map: &Map) -> Vec<bool> {
        (0..ROWS * COLS)
            .map(|i| {
                let (r, c) = (i / COLS, i % COLS);
                r > 0 && c > 0 && r + 1 < ROWS && c + 1 < COLS && !free(map, r, c)
            })
            .collect()
    }

    /// Free cells squeezed between obstacles: the run of free cells through them, across or
    /// down, is at most two long (a door gap, a corridor).
    fn narrow_cells(map: &Map) -> Vec<bool> {
        let run = |r: usize, c: usize, dr: isize, dc: isize| {
            let mut n = 0;
            let (mut rr, mut cc) = (r as isize + dr, c as isize + dc);
            while !map.is_obstacle_at(rr, cc) {
                n += 1;
                rr += dr;
                cc += dc;
            }
            n
        };
        (0..ROWS * COLS)
            .map(|i| {
                let (r, c) = (i / COLS, i % COLS);
                free(map, r, c)
                    && (1 + run(r, c, 0, -1) + run(r, c, 0, 1) <= 2
                        || 1 + run(r, c, -1, 0) + run(r, c, 1, 0) <= 2)
            })
            .collect()
    }

    #[test]
    fn the_helpers_see_an_empty_room_as_one_open_space() {
        let map = training_map("empty").unwrap();
        assert!(has_free_block(&map, 38, 58));
        assert!(!narrow_cells(&map).contains(&true));
        assert!(group_sizes(&interior_obstacles(&map)).is_empty());
        let dist = distances(&map, Pos::new(1, 1));
        assert_eq!(dist[map.index(Pos::new(38, 58))], Some(37 + 57));
        assert_eq!(free_neighbours(&map, 1, 1), 2);
        assert_eq!(free_neighbours(&map, 5, 5), 4);
    }

    /// Fails unless `cond`, with the message.
    fn need(cond: bool, msg: impl FnOnce() -> String) -> std::result::Result<(), String> {
        if cond { Ok(()) } else { Err(msg()) }
    }

    /// The messy room: cluttered, and entered through a narrow corridor from the start.
    fn looks_like_messy_room(map: &Map) -> std::result::Result<(), String> {
        // Every path from the start crosses each breadth-first level, so a far level of at most
        // two cells beyond which lies most of the map is a narrow corridor into the room.
        let dist = distances(map, Pos::new(1, 1));
        let free_total = map.free_cells();
        let max = dist.iter().flatten().max().copied().unwrap_or(0);
        let corridor = (10..max).find(|&d| {
            let level = dist.iter().filter(|&&x| x == Some(d)).count();
            let beyond = dist.iter().filter(|&&x| x.is_some_and(|x| x > d)).count();
            level <= 2 && beyond * 10 >= free_total * 8
        });
        need(corridor.is_some(), || {
            "no narrow corridor at least 10 cells long".into()
        })?;
        let clutter = interior_obstacles(map);
        let in_room = (12 * COLS..39 * COLS).filter(|&i| clutter[i]).count();
        need(in_room >= 60, || {
            format!("{in_room} obstacle cells in the room")
        })?;
        let pieces = group_sizes(&clutter).len();
        need(pieces >= 30, || format!("{pieces} separate obstacles"))
    }

    /// The office: rooms that come apart when the door gaps are closed, and big furniture.
    fn looks_like_office(map: &Map) -> std::result::Result<(), String> {
        let narrow = narrow_cells(map);
        let open: Vec<bool> = (0..ROWS * COLS)
            .map(|i| free(map, i / COLS, i % COLS) && !narrow[i])
            .collect();
        let rooms = group_sizes(&open).into_iter().filter(|&n| n >= 30).count();
        need(rooms >= 6, || format!("{rooms} rooms"))?;
        let doors = narrow.iter().filter(|&&n| n).count();
        need(doors * 5 < map.free_cells(), || {
            format!("{doors} narrow cells")
        })?;
        let furniture = group_sizes(&interior_obstacles(map))
            .into_iter()
            .filter(|&n| (4..100).contains(&n))
            .count();
        need(furniture >= 10, || {
            format!("{furniture} pieces of furniture")
        })
    }

    /// The passage: a huge empty room, and a long pathway winding away from it.
    fn looks_like_passage(map: &Map) -> std::result::Result<(), String> {
        need(has_free_block(map, 25, 25), || {
            "no 25 x 25 empty room".into()
        })?;
        need(!has_free_block(map, 38, 40), || {
            "the whole room is empty".into()
        })?;
        let narrow = narrow_cells(map).iter().filter(|&&n| n).count();
        need(narrow >= 200, || format!("{narrow} pathway cells"))?;
        // In the empty room no cell is more than 94 moves away; the pathway winds much further.
        let far = distances(map, Pos::new(1, 1))
            .into_iter()
            .flatten()
            .max()
            .unwrap_or(0);
        need(far >= 250, || format!("farthest cell {far} moves away"))
    }

    /// Whether a cell `(row, col)` lies in a band along one wall.
    type Within = fn(usize, usize) -> bool;

    /// The museum: a solid centre, and at least three free-standing sculptures along each wall.
    fn looks_like_museum(map: &Map) -> std::result::Result<(), String> {
        let centre = (17..=22).all(|r| (27..=32).all(|c| !free(map, r, c)));
        need(centre, || "the centre is not a solid sculpture".into())?;
        let sculptures = groups(&interior_obstacles(map));
        let near = |side: Within| {
            sculptures
                .iter()
                .filter(|g| g.iter().all(|&(r, c)| side(r, c)))
                .count()
        };
        let sides: [(&str, Within); 4] = [
            ("top", |r, _| r <= 5),
            ("bottom", |r, _| r >= 34),
            ("left", |_, c| c <= 5),
            ("right", |_, c| c >= 54),
        ];
        for (side, within) in sides {
            let n = near(within);
            need(n >= 3, || format!("{n} sculptures along the {side} wall"))?;
        }
        Ok(())
    }

    /// The maze: one-cell pathways, and one 5 x 5 room far from the start.
    fn looks_like_maze(map: &Map) -> std::result::Result<(), String> {
        // Room cells are those in a 2 x 2 free square; the pathways have none.
        let mut room = vec![false; ROWS * COLS];
        for r in 1..ROWS - 2 {
            for c in 1..COLS - 2 {
                if all_free(map, r, c, 2, 2) {
                    for (dr, dc) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                        room[(r + dr) * COLS + c + dc] = true;
                    }
                }
            }
        }
        let rooms = group_sizes(&room);
        need(rooms == [25], || format!("open areas of {rooms:?} cells"))?;
        need(has_free_block(map, 4, 4), || "no 4 x 4 room".into())?;
        let pathway: Vec<(usize, usize)> = (0..ROWS * COLS)
            .map(|i| (i / COLS, i % COLS))
            .filter(|&(r, c)| free(map, r, c) && !room[r * COLS + c])
            .collect();
        let corridor_like = pathway
            .iter()
            .filter(|&&(r, c)| free_neighbours(map, r, c) <= 2)
            .count();
        need(corridor_like * 10 >= pathway.len() * 8, || {
            format!(
                "{corridor_like} of {} pathway cells have at most 2 free neighbours",
                pathway.len()
            )
        })?;
        let dist = distances(map, Pos::new(1, 1));
        let depth = (0..ROWS * COLS)
            .filter(|&i| room[i])
            .filter_map(|i| dist[i])
            .min()
            .unwrap_or(0);
        need(depth >= 300, || {
            format!("the room is {depth} moves from the start")
        })
    }

    type Check = fn(&Map) -> std::result::Result<(), String>;

    const CHECKS: [(&str, Check); 5] = [
        ("messy_room", looks_like_messy_room),
        ("office", looks_like_office),
        ("passage", looks_like_passage),
        ("museum", looks_like_museum),
        ("maze", looks_like_maze),
    ];

    fn check_own(name: &str) {
        let (_, check) = CHECKS.iter().find(|(n, _)| *n == name).unwrap();
        if let Err(e) = check(&training_map(name).unwrap()) {
            panic!("{name}: {e}");
        }
    }

    #[test]
    fn messy_room_is_cluttered_and_entered_through_a_narrow_corridor() {
        check_own("messy_room");
    }

    #[test]
    fn office_splits_into_rooms_when_its_doors_are_closed() {
        check_own("office");
    }

    #[test]
    fn passage_has_a_huge_empty_room_and_a_long_winding_pathway() {
        check_own("passage");
    }

    #[test]
    fn museum_has_a_central_sculpture_and_sculptures_along_every_wall() {
        check_own("museum");
    }

    #[test]
    fn maze_is_one_cell_pathways_with_a_little_room_deep_inside() {
        check_own("maze");
    }

    #[test]
    fn each_maps_check_fails_on_every_other_training_map() {
        for (name, check) in CHECKS {
            for map in training_maps().iter().filter(|m| m.name() != name) {
                assert!(
                    check(map).is_err(),
                    "the {name} check passes on {}",
                    map.name()
                );
            }
        }
    }

    #[test]
    fn unknown_map_names_the_choices() {
        let e = training_map("kitchen").unwrap_err().to_string();
        assert!(e.contains("messy_room"), "{e}");
    }
}
