//! The store's posture vectors as the engine reads them ([`StoredTakes`]): streamed one take
//! at a time, for training and mapping (the write side) and for re-ranking (the read side).

use crate::background::Pacer;
use crate::error::Result;
use crate::store::{Store, StoreError};
use motionmap_engine::generation::{Span, StoredVectors};
use motionmap_engine::index::FileId;
use motionmap_engine::samples::TakeSource;
use std::sync::Mutex;

/// Takes read from the store in the order of `ids` (or of the ids a query asks for). A store
/// error ends the visit early and is kept for [`StoredTakes::check`].
pub struct StoredTakes<'a> {
    store: &'a Store,
    ids: Vec<FileId>,
    error: Mutex<Option<StoreError>>,
    /// Paces a [`TakeSource`] visit take by take (background work only, never a query).
    pacer: Option<Mutex<Pacer>>,
}

impl<'a> StoredTakes<'a> {
    /// The takes `ids` of `store` (for [`TakeSource`]; a [`StoredVectors`] visit names its
    /// own).
    pub fn new(store: &'a Store, ids: Vec<FileId>) -> Self {
        StoredTakes {
            store,
            ids,
            error: Mutex::new(None),
            pacer: None,
        }
    }

    /// The same takes, visited as background work: a [`TakeSource`] visit rests between
    /// takes while requests are being answered ([`Pacer`]).
    pub fn paced(self) -> Self {
        StoredTakes {
            pacer: Some(Mutex::new(Pacer::new())),
            ..self
        }
    }

    /// The first store error a visit met.
    pub fn check(self) -> Result<()> {
        match self.error.into_inner().unwrap_or_else(|e| e.into_inner()) {
            Some(e) => Err(e.into()),
            None => Ok(()),
        }
    }

    fn visit_ids(&self, ids: &[FileId], f: &mut dyn FnMut(FileId, &[f32]) -> bool) {
        if let Err(e) = self.store.visit_vectors(ids, f) {
            *self.error.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
        }
    }
}

impl TakeSource for StoredTakes<'_> {
    fn visit_while(&self, f: &mut dyn FnMut(u32, &[f32]) -> bool) {
        match &self.pacer {
            None => self.visit_ids(&self.ids, f),
            Some(pacer) => self.visit_ids(&self.ids, &mut |id, v| {
                pacer.lock().unwrap_or_else(|e| e.into_inner()).step();
                f(id, v)
            }),
        }
    }
}

impl StoredVectors for StoredTakes<'_> {
    fn visit(&self, ids: &[FileId], f: &mut dyn FnMut(FileId, &[f32])) {
        self.visit_ids(ids, &mut |id, v| {
            f(id, v);
            true
        });
    }

    fn visit_spans(&self, spans: &[Span], dim: usize, f: &mut dyn FnMut(usize, &[f32])) {
        if let Err(e) = self.store.visit_vector_spans(spans, dim, f) {
            *self.error.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
        }
    }
}
