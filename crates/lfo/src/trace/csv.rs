//! Trace CSV files (spec: `docs/formats.md`). TO BE WRITTEN BY HELPER.

use super::Trace;
use crate::error::Result;
use crate::world::Map;
use std::io::{Read, Write};
use std::path::Path;

pub struct TraceReader<R: Read> {
    _r: R,
}

impl<R: Read> Iterator for TraceReader<R> {
    type Item = Result<Trace>;
    fn next(&mut self) -> Option<Self::Item> {
        todo!()
    }
}

pub fn read_traces(_path: &Path, _map: Option<&Map>) -> Result<Vec<Trace>> {
    todo!()
}

pub fn read_traces_str(_text: &str, _file: &str, _map: Option<&Map>) -> Result<Vec<Trace>> {
    todo!()
}

pub fn write_traces(_path: &Path, _traces: &[Trace]) -> Result<()> {
    todo!()
}

pub fn write_traces_to(_w: &mut dyn Write, _traces: &[Trace]) -> Result<()> {
    todo!()
}
