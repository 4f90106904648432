//! An FMU archive unpacked as a host does it (FMI 2.0 section 2.3): the zip extracted into a
//! temporary folder, modelDescription.xml read, the co-simulation binary
//! `binaries/linux64/<modelIdentifier>.so` dlopened, and the `file:` URI of `resources/`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::api::Library;
use crate::description::Description;

/// The platform folder of this host's binaries (FMI 2.0 section 2.3).
pub const PLATFORM: &str = "linux64";

/// An unpacked FMU; the folder is removed on drop.
pub struct Unpacked {
    pub dir: PathBuf,
    pub desc: Description,
    /// the binary, loaded
    pub lib: Library,
    /// fmuResourceLocation: `file://<dir>/resources`
    pub resources: String,
    /// how long dlopen and the symbol lookups took
    pub load_time: Duration,
}

impl Unpacked {
    /// Unpacks `fmu` into a fresh folder under the system's temporary directory (named after
    /// `tag` and the process id) and loads its co-simulation binary.
    pub fn open(fmu: &Path, tag: &str) -> Result<Unpacked, String> {
        let dir = std::env::temp_dir().join(format!("fmi-host-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let file = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
        zip::ZipArchive::new(file).and_then(|mut z| z.extract(&dir)).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let opened = (|| {
            let xml_path = dir.join("modelDescription.xml");
            let xml = std::fs::read_to_string(&xml_path).map_err(|e| format!("{}: {e}", xml_path.display()))?;
            let desc = Description::parse(&xml).map_err(|e| format!("{}: {e}", fmu.display()))?;
            let id =
                desc.co_simulation.clone().ok_or_else(|| format!("{}: no CoSimulation interface", fmu.display()))?;
            let t = Instant::now();
            let lib = Library::load(&dir.join("binaries").join(PLATFORM).join(format!("{id}.so")))?;
            Ok((desc, lib, t.elapsed()))
        })();
        match opened {
            Ok((desc, lib, load_time)) => {
                let resources = format!("file://{}", dir.join("resources").display());
                Ok(Unpacked { dir, desc, lib, resources, load_time })
            }
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                Err(e)
            }
        }
    }
}

impl Drop for Unpacked {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
