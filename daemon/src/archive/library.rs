//! The team's library as the archive serves it ([`Library`]): listing tags, putting them on
//! takes and removing them (each argument validated in [`crate::request`], each change
//! committed durably before it is answered, with the changes waiting beside it, and logged
//! with its author), export and import, and the backup of the whole database. Which
//! segments a tag covers, for searches, is `read::tagged`.

use super::shared::Shared;
use crate::error::{Error, Result};
use crate::request::{NewTag, TagQuery};
use crate::store::{self, Tag};
use std::path::Path;
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

/// A tag as listed: the record, and whether no take has its path (an orphan).
#[derive(Debug, Clone, PartialEq)]
pub struct Listed {
    pub tag: Tag,
    pub orphan: bool,
}

/// The tags of the archive.
pub struct Library {
    shared: Arc<Shared>,
}

fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

impl Library {
    pub(super) fn new(shared: Arc<Shared>) -> Library {
        Library { shared }
    }

    fn listed(&self, tag: Tag) -> Listed {
        let orphan = !self.shared.serving().files.contains_key(&tag.path);
        Listed { tag, orphan }
    }

    /// The tags `q` asks for, by id.
    pub fn list(&self, q: &TagQuery) -> Vec<Listed> {
        let s = self.shared.serving();
        let book = self.shared.store.tags();
        book.iter()
            .filter(|t| q.file.as_ref().is_none_or(|f| &t.path == f))
            .filter(|t| q.names.iter().all(|n| t.names.contains(n)))
            .map(|t| Listed {
                orphan: !s.files.contains_key(&t.path),
                tag: t.clone(),
            })
            .filter(|l| !q.orphans || l.orphan)
            .collect()
    }

    /// Puts `new` on its take for `author`. The take must be known (a range: indexed, with
    /// those frames).
    pub fn add(&self, new: &NewTag, author: &str) -> Result<Listed> {
        {
            let s = self.shared.serving();
            let record = s.file(&new.file)?;
            if let Some((start, end)) = new.range {
                let record = s.indexed(&record.path)?;
                if end >= record.frames {
                    return Err(Error::BadArgument(format!(
                        "frames {start}..={end} are out of range: {} has frames 0..={}",
                        new.file,
                        record.frames.saturating_sub(1)
                    )));
                }
            }
        }
        let tag = self.shared.store.add_tag(store::NewTag {
            path: new.file.clone(),
            range: new.range,
            names: new.names.clone(),
            note: new.note.clone(),
            author: author.to_string(),
            created_ms: now_ms(),
        })?;
        // Checked above: the take changed in between.
        let tag = tag.ok_or_else(|| Error::Changed(new.file.clone()))?;
        tracing::info!(token = %author, id = tag.id, file = %tag.path, range = ?tag.range, tags = ?tag.names, "tag added");
        Ok(self.listed(tag))
    }

    /// Removes tag `id` for `author`.
    pub fn remove(&self, id: u64, author: &str) -> Result<Listed> {
        let tag = self
            .shared
            .store
            .remove_tag(id)?
            .ok_or(Error::UnknownTag(id))?;
        tracing::info!(token = %author, id, file = %tag.path, tags = ?tag.names, "tag removed");
        Ok(self.listed(tag))
    }

    /// Every tag, for an export.
    pub fn export(&self) -> Vec<Listed> {
        self.list(&TagQuery::default())
    }

    /// Merges exported tags for `author` (names and notes validated by the caller): the
    /// number added and the number already here.
    pub fn import(&self, tags: &[Tag], author: &str) -> Result<(usize, usize)> {
        let (added, skipped) = self.shared.store.import_tags(tags)?;
        tracing::info!(token = %author, added = added.len(), skipped, "tags imported");
        Ok((added.len(), skipped))
    }

    /// A consistent copy of the whole database at `to`, for `author`; its size.
    pub fn backup(&self, to: &Path, author: &str) -> Result<u64> {
        let bytes = self.shared.store.backup(to)?;
        tracing::info!(token = %author, file = %to.display(), bytes, "backup written");
        Ok(bytes)
    }

    /// Where a backup is written before it is sent: beside the database when the daemon
    /// knows it, else the temp folder.
    pub fn backup_dir(&self) -> std::path::PathBuf {
        (self.shared.store.path())
            .and_then(Path::parent)
            .map(|d| {
                if d.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    d
                }
            })
            .map_or_else(std::env::temp_dir, Path::to_path_buf)
    }
}
