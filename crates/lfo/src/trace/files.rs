//! What a file on disk holds, and the thesis's training set.

use super::{Trace, record};
use crate::agents::StrategyKind;
use crate::error::{Error, Result};
use crate::world::{Map, MapFormat};
use std::io::{BufRead, BufReader};
use std::path::Path;

/// The two kinds of file `lfo` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    Map,
    Trace,
}

/// Tells a map file from a trace file: `.txt`/`.map` are maps; a `.csv` is a map when its header
/// has an `obstacle` column (the cell CSV), else a trace.
pub fn file_kind(path: &Path) -> Result<FileKind> {
    if matches!(MapFormat::for_path(path), Ok(MapFormat::Text)) {
        return Ok(FileKind::Map);
    }
    let file = crate::fsio::open(path)?;
    let mut header = String::new();
    BufReader::new(file)
        .read_line(&mut header)
        .map_err(|e| Error::io(path, e))?;
    let is_map = header.split(',').any(|h| h.trim() == "obstacle");
    Ok(if is_map {
        FileKind::Map
    } else {
        FileKind::Trace
    })
}

/// The thesis's training traces of one strategy (Section 4.3): one episode of `steps` observations
/// on each map, starting at the map's start, labelled with the strategy and the map (the episode id
/// is the map's name). Each episode's seed derives from `master_seed`, the strategy and the map.
pub fn training_traces(
    kind: StrategyKind,
    maps: &[Map],
    steps: usize,
    master_seed: u64,
) -> Result<Vec<Trace>> {
    maps.iter()
        .map(|map| {
            let seed = crate::seed::derive(master_seed, &["train", kind.name(), map.name()]);
            let trace = record(map, &mut kind.build(seed), None, steps, seed)?;
            Ok(trace.labelled(Some(kind.name()), Some(map.name()), Some(map.name())))
        })
        .collect()
}
