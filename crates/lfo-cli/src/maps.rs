//! `lfo maps ...`

use crate::output::{Outputs, existing};
use anyhow::Result;
use clap::{Args, Subcommand};
use lfo::world::{self, MapFormat, RandomMapParams, TRAINING_MAPS, load_map, write_map};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum MapsCommand {
    /// List the six built-in training maps.
    List,
    /// Print a map (built-in name or file) as text.
    Show {
        /// A built-in map name (see `lfo maps list`) or a map file (.txt, .map or .csv).
        map: String,
        /// Also draw the map as a PNG picture into this file.
        #[arg(long)]
        png: Option<PathBuf>,
    },
    /// Generate a random test map (thesis Section 5.1, Step Two).
    Random(RandomArgs),
    /// Convert a map between the text and cell CSV formats (chosen by OUT's extension).
    Convert {
        /// Input map: built-in name or file (format detected by content).
        input: String,
        /// Output file: .txt/.map for text, .csv for cell CSV.
        output: PathBuf,
    },
}

#[derive(Args)]
pub struct RandomArgs {
    /// Number of single-cell obstacles scattered over the interior.
    #[arg(long, default_value_t = 300)]
    obstacles: usize,
    /// Seed of the generator: the same seed gives the same map.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of rectangular obstacles, placed before the single cells.
    #[arg(long, default_value_t = 0)]
    rects: usize,
    /// Smallest side of a rectangle.
    #[arg(long, default_value_t = 2)]
    rect_min: usize,
    /// Largest side of a rectangle.
    #[arg(long, default_value_t = 6)]
    rect_max: usize,
    /// Fill pockets that cannot be reached from the start, so every free cell is reachable.
    #[arg(long)]
    connected: bool,
    /// Rows, border walls included (rows x cols at most 16777216 cells, e.g. 4096 x 4096).
    #[arg(long, default_value_t = 40)]
    rows: usize,
    /// Columns, border walls included.
    #[arg(long, default_value_t = 60)]
    cols: usize,
    /// Output file: .txt/.map for text, .csv for cell CSV.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(cmd: MapsCommand) -> Result<()> {
    match cmd {
        MapsCommand::List => {
            for (name, _) in TRAINING_MAPS {
                let map = world::training_map(name)?;
                println!(
                    "{name:<12} {} x {}, {} free cells",
                    map.rows(),
                    map.cols(),
                    map.free_cells()
                );
            }
        }
        MapsCommand::Show { map: name, png } => {
            let map = load_map(&name)?;
            if let Some(path) = png {
                let mut outputs = Outputs::new(existing(&name));
                outputs.declare(&path)?;
                crate::check_drawable(&map, 0)?;
                let figure =
                    lfo::report::plot::map_figure(&map, None, &format!("Map {}", map.name()))?;
                outputs.stage_bytes(&path, &figure.png)?;
                outputs.commit()?;
                eprintln!("wrote {}", path.display());
            }
            println!("; name: {}", map.name());
            print!("{}", map.to_ascii());
        }
        MapsCommand::Random(a) => {
            let params = RandomMapParams {
                rows: a.rows,
                cols: a.cols,
                obstacles: a.obstacles,
                rects: a.rects,
                rect_side: (a.rect_min, a.rect_max),
                connected: a.connected,
            };
            Outputs::new(None).declare(&a.out)?;
            MapFormat::for_path(&a.out)?;
            let map = params.generate(a.seed)?;
            write_map(&map, &a.out)?;
            eprintln!(
                "wrote {} ({} free cells)",
                a.out.display(),
                map.free_cells()
            );
        }
        MapsCommand::Convert { input, output } => {
            let map = load_map(&input)?;
            Outputs::new(existing(&input)).declare(&output)?;
            write_map(&map, &output)?;
            eprintln!("wrote {}", output.display());
        }
    }
    Ok(())
}
