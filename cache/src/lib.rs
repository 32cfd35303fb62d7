//! What is derived from the database and the parameters that shape it — the database's sampled
//! and labelled models, the belief's class models, the registrar's templates, the planner's class
//! views — built once and kept on disk: one file per key, read part by part, rebuilt when it is
//! missing, stale, foreign or corrupt, never trusted otherwise.
//!
//! *Key*: XXH3 of the file format, the code that derives (`build.rs`: the deriving crates'
//! sources and `Cargo.lock`), the database's sources (`world::Database::source`: the manifest and
//! its mesh files' bytes) and the parameters that shape the parts (the registrar's that build
//! templates, `registrar::template::TemplateShape`; the planner's sampling and direction bins;
//! the belief's self margin) — not the others, so a change of, say, the policy, `accept_error`
//! or the SAC-IA iterations keeps the cache.
//!
//! *File*: [`MAGIC`], the format, the key, the header's length and hash, the header (postcard:
//! what was built from what, when, how long it took, and each section's place, length and
//! hash), then the sections (postcard; grids and points as runs of little-endian bytes). A
//! process reads the header and only the sections it needs, each checked against its hash
//! before it is decoded, and what is decoded checked by its own crate before anything indexes
//! it (`ObjectModel::check`, `ClassModel::with_mesh`, `Template::check`, the grids' and views'
//! deserialisers): sizes that agree, the classes in the database's order.
//!
//! *Where*: `$VANTAGE_CACHE` (a folder, or `off` to derive in memory every time), else
//! `$XDG_CACHE_HOME/vantage`, `~/.cache/vantage`, or the temporary folder. Written to a
//! temporary file and renamed, so processes building at once never see half a file; the
//! [`KEEP`] most recently used files are kept. A folder that cannot be written: each process
//! derives only its own parts in memory, as without a cache.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

use belief::ClassModel;
use pipeline::StageParams;
use planner::visibility::ClassView;
use registrar::template::Template;
use serde::{Deserialize, Serialize};
use world::{Database, WorldError};
use xxhash_rust::xxh3::xxh3_64;

pub use pipeline::{Derived, Parts};

/// The first bytes of a cache file.
pub const MAGIC: &[u8; 16] = b"VANTAGE DERIVED\n";
/// The layout of the file and of what its sections hold; a file of another is rebuilt.
pub const FORMAT: u32 = 1;
/// The hash of the deriving code this build was made from (`build.rs`).
pub const CODE: &str = env!("VANTAGE_DERIVATION_CODE");
/// Cache files kept in the folder (the most recently used): about 75 MiB each for the built-in
/// database.
pub const KEEP: usize = 4;

/// How a temporary cache file's name ends, and the age past which one is a dead writer's.
const TEMP_SUFFIX: &str = ".tmp";
const TEMP_MAX_AGE: std::time::Duration = std::time::Duration::from_secs(600);

/// Why a cache is not there.
const NONE_YET: &str = "none built yet for this database and these parameters";

/// Magic, format, key, header length, header hash.
const PREFIX: usize = 16 + 4 + 8 + 8 + 8;

/// What the cache's sections are called, in the file's order.
const DATABASE: &str = "database";
const MODELS: &str = "models";
const TEMPLATES: &str = "templates";
const VIEWS: &str = "views";

/// Where cache files go.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    Dir(PathBuf),
    /// `VANTAGE_CACHE=off`: derived in memory by every process.
    Off,
}

impl Location {
    /// `$VANTAGE_CACHE`, else the user's cache folder, else the temporary folder.
    pub fn from_env() -> Self {
        let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
        if let Some(v) = var("VANTAGE_CACHE") {
            return if v == "off" {
                Location::Off
            } else {
                Location::Dir(PathBuf::from(v))
            };
        }
        let dir = var("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| var("HOME").map(|h| PathBuf::from(h).join(".cache")))
            .unwrap_or_else(std::env::temp_dir);
        Location::Dir(dir.join("vantage"))
    }

    /// The value of `VANTAGE_CACHE` that names this location (for a child process).
    pub fn env_value(&self) -> std::ffi::OsString {
        match self {
            Location::Dir(d) => d.clone().into_os_string(),
            Location::Off => "off".into(),
        }
    }
}

/// What a cache is keyed by: the database `spec` names and the parameters that shape the parts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Key(pub u64);

impl Key {
    pub fn of(spec: &str, params: &StageParams) -> Result<Self, WorldError> {
        let shaping = serde_json::json!({
            "templates": registrar::template::TemplateShape::of(&params.registrar),
            "planner_samples": params.planner.samples,
            "planner_direction_bin_deg": params.planner.direction_bin_deg,
            "belief_self_margin": params.belief.visibility.self_margin,
        })
        .to_string();
        let mut bytes = FORMAT.to_le_bytes().to_vec();
        bytes.extend_from_slice(CODE.as_bytes());
        bytes.extend_from_slice(shaping.as_bytes());
        bytes.extend_from_slice(&Database::source(spec)?);
        Ok(Key(xxh3_64(&bytes)))
    }

    pub fn file_name(&self) -> String {
        format!("{:016x}.derived", self.0)
    }
}

impl std::fmt::Display for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// What a cache file says of itself.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    /// The database as named when the file was built.
    pub database: String,
    pub classes: Vec<String>,
    pub code: String,
    /// Seconds since the Unix epoch.
    pub built_at: u64,
    /// Each part's build time (ms), the database's included.
    pub build_ms: Vec<(String, f64)>,
    pub sections: Vec<Section>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Section {
    pub name: String,
    /// From the start of the file.
    pub offset: u64,
    pub len: u64,
    /// XXH3 of its bytes.
    pub hash: u64,
}

/// How the derived data came to be.
#[derive(Clone, Debug)]
pub enum Provenance {
    Loaded {
        path: PathBuf,
        ms: f64,
    },
    /// Derived here; `path` is the file written (none when the cache is off or could not be
    /// written), `why` the reason the cache was not used.
    Built {
        path: Option<PathBuf>,
        why: String,
        ms: f64,
    },
}

impl std::fmt::Display for Provenance {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Provenance::Loaded { path, ms } => {
                write!(f, "derived data read from {} in {ms:.0} ms", path.display())
            }
            Provenance::Built { path, why, ms } => {
                write!(f, "derived data built in {ms:.0} ms ({why})")?;
                match path {
                    Some(p) => write!(f, "; kept in {}", p.display()),
                    None => Ok(()),
                }
            }
        }
    }
}

/// The database and the parts asked for.
pub struct Opened {
    pub db: Database,
    pub derived: Derived,
    pub provenance: Provenance,
}

/// The database `spec` names and the `parts` of what is derived from it under `params`: read
/// from the cache at `location` when it holds them, else built (all parts, so that the next process finds
/// them) and kept. `progress` hears what is being built. An error only for a database that
/// cannot be loaded; a cache that cannot be read or written is built around and said so.
pub fn open(
    location: &Location,
    spec: &str,
    params: &StageParams,
    parts: Parts,
    progress: &mut dyn FnMut(&str),
) -> Result<Opened, WorldError> {
    let t = Instant::now();
    let key = Key::of(spec, params)?;
    // Only the parts asked for, in memory, the views cast on demand: when nothing can be kept,
    // building the rest would be wasted.
    let in_memory = |why: String| -> Result<Opened, WorldError> {
        let db = Database::load(spec)?;
        let derived = Derived::build(&db, params, parts);
        Ok(Opened {
            db,
            derived,
            provenance: Provenance::Built {
                path: None,
                why,
                ms: ms(t),
            },
        })
    };
    let dir = match location.clone() {
        Location::Off => return in_memory("the cache is off (VANTAGE_CACHE=off)".into()),
        Location::Dir(dir) => dir,
    };
    let path = dir.join(key.file_name());
    let why = match read(&path, key, parts) {
        Ok((mut db, derived)) => {
            db.origin = spec.to_string();
            // Used now: the last to be pruned.
            let _ = File::options()
                .append(true)
                .open(&path)
                .and_then(|f| f.set_modified(SystemTime::now()));
            return Ok(Opened {
                db,
                derived,
                provenance: Provenance::Loaded { path, ms: ms(t) },
            });
        }
        Err(why) => why_not(&dir, spec, why),
    };
    if let Err(e) = writable(&dir) {
        let why = format!("{why}; {} cannot be written: {e}", dir.display());
        progress(&format!("deriving in memory ({why}) …"));
        return in_memory(why);
    }
    progress(&format!("building the derived data of {spec} ({why}) …"));
    let (db, derived, written) = build(spec, params, &dir, key, progress)?;
    let derived = derived.keep(parts);
    let path = match written {
        Ok(p) => Some(p),
        Err(e) => {
            progress(&format!("could not keep it in {}: {e}", dir.display()));
            None
        }
    };
    Ok(Opened {
        db,
        derived,
        provenance: Provenance::Built {
            path,
            why,
            ms: ms(t),
        },
    })
}

/// Whether a file can be made in `dir` (made if need be): tried before building every part to
/// keep them.
fn writable(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    tempfile::Builder::new()
        .prefix(".probe")
        .suffix(TEMP_SUFFIX)
        .tempfile_in(dir)
        .map(drop)
}

/// What [`rebuild`] made.
pub struct Built {
    pub path: PathBuf,
    pub key: Key,
    pub header: Header,
    pub bytes: u64,
}

/// Builds every part anew and writes the cache file (`vantage db build`).
pub fn rebuild(
    location: &Location,
    spec: &str,
    params: &StageParams,
    progress: &mut dyn FnMut(&str),
) -> Result<Built, RebuildError> {
    let key = Key::of(spec, params)?;
    let dir = match location.clone() {
        Location::Dir(d) => d,
        Location::Off => return Err(RebuildError::Off),
    };
    let (_, _, written) = build(spec, params, &dir, key, progress)?;
    let path = written.map_err(|e| RebuildError::Write(dir.clone(), e))?;
    let (_, header, bytes) = read_header(&path, key).map_err(RebuildError::ReadBack)?;
    Ok(Built {
        path,
        key,
        header,
        bytes,
    })
}

#[derive(Debug, thiserror::Error)]
pub enum RebuildError {
    #[error(transparent)]
    Database(#[from] WorldError),
    #[error("the cache is off (VANTAGE_CACHE=off): nothing to build")]
    Off,
    #[error("writing the cache in {0}: {1}")]
    Write(PathBuf, std::io::Error),
    #[error("the cache just written does not read back: {0}")]
    ReadBack(String),
}

/// What is known of the cache for a database and parameters (`vantage db info`).
pub struct Inspection {
    pub key: Key,
    pub location: Location,
    /// The file this key names (none when the cache is off).
    pub path: Option<PathBuf>,
    /// Its header and size when it is there and sound, else why not.
    pub state: Result<(Header, u64), String>,
    /// How long reading every part back and checking it took (ms), as a run would.
    pub read_ms: f64,
}

pub fn inspect(
    location: &Location,
    spec: &str,
    params: &StageParams,
) -> Result<Inspection, WorldError> {
    let key = Key::of(spec, params)?;
    let location = location.clone();
    let path = match &location {
        Location::Dir(d) => Some(d.join(key.file_name())),
        Location::Off => None,
    };
    let t = Instant::now();
    let state = match &path {
        // Read as a run would read it, every part decoded and checked.
        Some(p) => read(p, key, Parts::ALL)
            .and_then(|_| read_header(p, key).map(|(_, header, bytes)| (header, bytes)))
            .map_err(|why| match p.parent() {
                Some(dir) => why_not(dir, spec, why),
                None => why,
            }),
        None => Err("the cache is off (VANTAGE_CACHE=off)".into()),
    };
    Ok(Inspection {
        key,
        location,
        path,
        state,
        read_ms: ms(t),
    })
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

type Written = Result<PathBuf, std::io::Error>;

/// Loads the database, derives every part, writes the file under `dir`.
fn build(
    spec: &str,
    params: &StageParams,
    dir: &Path,
    key: Key,
    progress: &mut dyn FnMut(&str),
) -> Result<(Database, Derived, Written), WorldError> {
    let t = Instant::now();
    let db = Database::load(spec)?;
    let mut build_ms = vec![(DATABASE.to_string(), ms(t))];
    progress(&format!(
        "database: {} classes, {:.0} ms",
        db.objects.len(),
        ms(t)
    ));
    let derived = Derived::build_to_keep(&db, params, &mut |name, took| {
        build_ms.push((name.to_string(), took));
        progress(&format!("{name}: {took:.0} ms"));
    });
    // The files read again for the build: kept only if they are still what the key says.
    let written = if Key::of(spec, params)? == key {
        write(dir, key, spec, &db, &derived, build_ms)
    } else {
        Err(std::io::Error::other(
            "the database's files changed while it was built; not kept",
        ))
    };
    Ok((db, derived, written))
}

fn encode<T: Serialize + ?Sized>(value: &T) -> std::io::Result<Vec<u8>> {
    postcard::to_stdvec(value).map_err(std::io::Error::other)
}

fn write(
    dir: &Path,
    key: Key,
    spec: &str,
    db: &Database,
    derived: &Derived,
    build_ms: Vec<(String, f64)>,
) -> Written {
    let blobs = [
        (DATABASE, encode(db)?),
        (MODELS, encode(&derived.models)?),
        (TEMPLATES, encode(&derived.templates)?),
        (VIEWS, encode(&*derived.views)?),
    ];
    let header_of = |start: u64| {
        let mut offset = start;
        let sections = blobs
            .iter()
            .map(|(name, b)| {
                let s = Section {
                    name: name.to_string(),
                    offset,
                    len: b.len() as u64,
                    hash: xxh3_64(b),
                };
                offset += b.len() as u64;
                s
            })
            .collect();
        Header {
            database: spec.to_string(),
            classes: db.objects.iter().map(|o| o.name.clone()).collect(),
            code: CODE.to_string(),
            built_at: SystemTime::now()
                .duration_since(SystemTime::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            build_ms: build_ms.clone(),
            sections,
        }
    };
    // The offsets depend on the header's length, which depends on the offsets' varints: encode
    // until it settles (twice at most in practice).
    let mut header = encode(&header_of(PREFIX as u64))?;
    loop {
        let again = encode(&header_of((PREFIX + header.len()) as u64))?;
        if again.len() == header.len() {
            header = again;
            break;
        }
        header = again;
    }
    std::fs::create_dir_all(dir)?;
    let path = dir.join(key.file_name());
    // A temporary file of a name no other writer has, renamed into place when whole: readers
    // never see half a file, and writers at once only waste their work.
    let temp = tempfile::Builder::new()
        .prefix(&format!(".{key}."))
        .suffix(TEMP_SUFFIX)
        .tempfile_in(dir)?;
    let mut f = std::io::BufWriter::new(temp);
    f.write_all(MAGIC)?;
    f.write_all(&FORMAT.to_le_bytes())?;
    f.write_all(&key.0.to_le_bytes())?;
    f.write_all(&(header.len() as u64).to_le_bytes())?;
    f.write_all(&xxh3_64(&header).to_le_bytes())?;
    f.write_all(&header)?;
    for (_, b) in &blobs {
        f.write_all(b)?;
    }
    let temp = f.into_inner().map_err(|e| e.into_error())?;
    temp.as_file().sync_all()?;
    temp.persist(&path).map_err(|e| e.error)?;
    prune(dir, &path);
    Ok(path)
}

/// Removes all but the [`KEEP`] most recently used cache files of `dir` (`kept` among them).
fn prune(dir: &Path, kept: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let modified = |p: &Path| p.metadata().ok()?.modified().ok();
    let paths: Vec<PathBuf> = entries.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    // What a writer killed mid-file left behind (a live writer's is younger).
    let now = SystemTime::now();
    for p in paths
        .iter()
        .filter(|p| p.to_string_lossy().ends_with(TEMP_SUFFIX))
    {
        let age = modified(p).and_then(|m| now.duration_since(m).ok());
        if age.is_some_and(|a| a > TEMP_MAX_AGE) {
            let _ = std::fs::remove_file(p);
        }
    }
    let mut files: Vec<(SystemTime, PathBuf)> = paths
        .into_iter()
        .filter(|p| p.extension().is_some_and(|x| x == "derived") && p != kept)
        .filter_map(|p| Some((modified(&p)?, p)))
        .collect();
    files.sort_by_key(|f| std::cmp::Reverse(f.0));
    for (_, p) in files.into_iter().skip(KEEP.saturating_sub(1)) {
        let _ = std::fs::remove_file(p);
    }
}

/// The header of the file at `path` if it is a sound cache of `key`, and the file's size.
fn read_header(path: &Path, key: Key) -> Result<(File, Header, u64), String> {
    read_any_header(path, Some(key))
}

/// [`read_header`]; with no key, of any key and any build (to say what a folder holds).
fn read_any_header(path: &Path, key: Option<Key>) -> Result<(File, Header, u64), String> {
    // One handle for the header and the sections: a file pruned meanwhile reads on.
    let mut file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(NONE_YET.into()),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let size = file.metadata().map_err(|e| e.to_string())?.len();
    let mut prefix = [0u8; PREFIX];
    file.read_exact(&mut prefix)
        .map_err(|_| "shorter than its header: corrupt".to_string())?;
    if &prefix[..16] != MAGIC {
        return Err("not a Vantage cache file".into());
    }
    let u32_at = |at: usize| u32::from_le_bytes(prefix[at..at + 4].try_into().expect("4 bytes"));
    let u64_at = |at: usize| u64::from_le_bytes(prefix[at..at + 8].try_into().expect("8 bytes"));
    let format = u32_at(16);
    if format != FORMAT {
        return Err(format!(
            "written in format {format}, this build reads {FORMAT}"
        ));
    }
    if key.is_some_and(|k| u64_at(20) != k.0) {
        return Err(format!(
            "built for another key ({:016x}): foreign",
            u64_at(20)
        ));
    }
    let (len, hash) = (u64_at(28), u64_at(36));
    if len > size {
        return Err("its header runs past its end: corrupt".into());
    }
    let mut header = vec![0u8; len as usize];
    file.read_exact(&mut header)
        .map_err(|_| "its header is cut short: corrupt".to_string())?;
    if xxh3_64(&header) != hash {
        return Err("its header does not match its hash: corrupt".into());
    }
    let header: Header =
        postcard::from_bytes(&header).map_err(|e| format!("its header does not decode: {e}"))?;
    if key.is_some() && header.code != CODE {
        return Err("built by other code: stale".into());
    }
    if let Some(s) = header
        .sections
        .iter()
        .find(|s| s.offset.checked_add(s.len).is_none_or(|end| end > size))
    {
        return Err(format!(
            "its {} section runs past its end: cut short",
            s.name
        ));
    }
    Ok((file, header, size))
}

/// `why` a cache of `spec` is not usable, with what else the folder holds of `spec` when there
/// is none for this key: a user asking why a run rebuilt wants to hear "stale", not "none".
fn why_not(dir: &Path, spec: &str, why: String) -> String {
    if !why.starts_with(NONE_YET) {
        return why;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return why;
    };
    let other = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "derived"))
        .find_map(|p| {
            let (_, h, _) = read_any_header(&p, None).ok()?;
            (h.database == spec).then_some((p, h))
        });
    match other {
        Some((p, h)) if h.code != CODE => format!(
            "{why}; {} holds one built by other code (another build of Vantage): stale",
            p.display()
        ),
        Some((p, _)) => format!(
            "{why}; {} holds one built with other parameters that shape it",
            p.display()
        ),
        None => why,
    }
}

/// A section's bytes, checked against its hash.
fn section_bytes(file: &mut File, s: &Section) -> Result<Vec<u8>, String> {
    let mut bytes = vec![0u8; s.len as usize];
    file.seek(SeekFrom::Start(s.offset))
        .and_then(|_| file.read_exact(&mut bytes))
        .map_err(|e| format!("reading its {} section: {e}", s.name))?;
    if xxh3_64(&bytes) != s.hash {
        return Err(format!(
            "its {} section does not match its hash: corrupt",
            s.name
        ));
    }
    Ok(bytes)
}

/// The database and the parts asked for, from a sound cache file of `key`; why not, otherwise.
fn read(path: &Path, key: Key, parts: Parts) -> Result<(Database, Derived), String> {
    let (mut file, header, _) = read_header(path, key)?;
    let mut section = |name: &str| -> Result<Vec<u8>, String> {
        let s = header
            .sections
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| format!("it has no {name} section"))?;
        section_bytes(&mut file, s)
    };
    fn decode<T: for<'a> Deserialize<'a>>(name: &str, bytes: &[u8]) -> Result<T, String> {
        postcard::from_bytes(bytes).map_err(|e| format!("its {name} section does not decode: {e}"))
    }
    let db: Database = decode(DATABASE, &section(DATABASE)?)?;
    let bad = |name: &str, why: String| format!("its {name} section is inconsistent: {why}");
    for o in &db.objects {
        o.check().map_err(|why| bad(DATABASE, why))?;
    }
    let classes = db.objects.len();
    let sized = |name: &str, n: usize| {
        if n == classes {
            Ok(())
        } else {
            Err(format!(
                "its {name} section has {n} classes, its database {classes}"
            ))
        }
    };
    let mut derived = Derived::default();
    if parts.models {
        let models: Vec<ClassModel> = decode(MODELS, &section(MODELS)?)?;
        sized(MODELS, models.len())?;
        derived.models = models
            .into_iter()
            .zip(&db.objects)
            .map(|(m, o)| m.with_mesh(o))
            .collect::<Result<_, _>>()
            .map_err(|why| bad(MODELS, why))?;
    }
    if parts.templates {
        let templates: Vec<Template> = decode(TEMPLATES, &section(TEMPLATES)?)?;
        sized(TEMPLATES, templates.len())?;
        for (k, (t, o)) in templates.iter().zip(&db.objects).enumerate() {
            t.check(k, o).map_err(|why| bad(TEMPLATES, why))?;
        }
        derived.templates = templates;
    }
    if parts.views {
        let views: Vec<ClassView> = decode(VIEWS, &section(VIEWS)?)?;
        sized(VIEWS, views.len())?;
        derived.views = views.into();
    }
    Ok((db, derived))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file whose every hash is right but whose parts disagree (a writer's bug): refused,
    /// never indexed.
    #[test]
    fn parts_that_disagree_are_refused_even_with_sound_hashes() {
        let mug = world::builtin::builtin_mesh("mug").unwrap();
        let object = world::ObjectModel::from_mesh(
            "mug",
            mug,
            Some(Some([0.0, 0.0])),
            Vec::new(),
            &world::DatabaseParams::default(),
        )
        .unwrap();
        let db = Database {
            objects: vec![object],
            origin: "test".into(),
        };
        let params = StageParams::default();
        let dir = tempfile::tempdir().unwrap();
        let key = Key(42);
        type Spoil = fn(&mut Database, &mut Derived);
        let spoil: [(&str, Spoil); 4] = [
            ("database", |db, _| {
                db.objects[0].labels.pop();
            }),
            ("models", |_, d| {
                d.models[0].labels.pop();
            }),
            ("models", |_, d| d.models[0].name = "cup".into()),
            ("templates", |_, d| d.templates[0].class_index = 3),
        ];
        let sound = Derived::build_to_keep(&db, &params, &mut |_, _| {});
        let path = write(dir.path(), key, "test", &db, &sound, Vec::new()).unwrap();
        assert!(read(&path, key, Parts::ALL).is_ok());
        for (section, how) in spoil {
            let mut db = Database {
                objects: vec![clone_object(&db.objects[0])],
                origin: "test".into(),
            };
            let mut derived = Derived::build_to_keep(&db, &params, &mut |_, _| {});
            how(&mut db, &mut derived);
            let path = write(dir.path(), key, "test", &db, &derived, Vec::new()).unwrap();
            let why = read(&path, key, Parts::ALL).err().expect("refused");
            assert!(
                why.contains(&format!("its {section} section is inconsistent")),
                "{why}"
            );
        }
    }

    fn clone_object(o: &world::ObjectModel) -> world::ObjectModel {
        world::ObjectModel {
            name: o.name.clone(),
            mesh: o.mesh.clone(),
            points: o.points.clone(),
            labels: o.labels.clone(),
            axis: o.axis,
            grasps: o.grasps.clone(),
        }
    }
}
