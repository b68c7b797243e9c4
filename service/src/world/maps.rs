//! Map versions: a ticket taken in arrival order before the slow decode, the built version
//! installed unless a newer one is already, and the lookups.
use super::{MapVersion, Refused, World};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::supervise::Trigger;
use std::sync::Arc;

/// A ticket for a map payload that arrived: taken in arrival order (before the slow decode),
/// presented again with the built version.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapTicket {
    /// The map id.
    pub map_id: String,
    /// Arrival sequence (also the version number when installed).
    pub seq: u64,
}

/// What a built map payload came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Installed {
    /// A new version, now current.
    New,
    /// The same grid as the current version, which stays (with its version number).
    Same,
    /// Nothing: the payload was refused, the last good version is kept.
    Nothing,
}

#[derive(Debug, Default)]
pub(super) struct MapSlot {
    /// The newest arrival sequence installed (0: none).
    installed_seq: u64,
    /// Builds in flight for this id.
    pending: usize,
    current: Option<Arc<MapVersion>>,
}

impl World {
    /// Registers the arrival of a map payload, before decoding it.
    ///
    /// # Errors
    /// [`Refused::Full`] when the id is new and [`Limits::max_maps`] ids are held.
    pub fn map_arriving(&self, map_id: &str) -> Result<MapTicket, Refused> {
        let mut s = self.lock();
        if !s.maps.contains_key(map_id) && s.maps.len() >= self.limits.max_maps {
            return Err(Refused::Full(format!("{} maps held", self.limits.max_maps)));
        }
        s.next_seq += 1;
        let seq = s.next_seq;
        s.maps.entry(map_id.to_string()).or_default().pending += 1;
        Ok(MapTicket { map_id: map_id.to_string(), seq })
    }

    /// Installs a built version (or, with `None`, records that the payload was refused).
    /// A version older than the one installed is dropped; so is any build for an id deleted
    /// since its arrival. A grid equal to the installed one (a publisher putting its map
    /// again, a late joiner's fetch crossing the put) keeps the installed version: nothing
    /// changed, so no version, no trigger and no re-check of the tracked plans.
    ///
    /// # Errors
    /// [`Refused::Superseded`] when a newer version is installed already or the map was
    /// deleted meanwhile (the build is dropped).
    pub fn map_built(&self, ticket: &MapTicket, built: Option<MapVersion>) -> Result<Installed, Refused> {
        let mut s = self.lock();
        let Some(slot) = s.maps.get_mut(&ticket.map_id) else { return Err(Refused::Superseded) };
        slot.pending = slot.pending.saturating_sub(1);
        let result = match built {
            Some(v) if ticket.seq > slot.installed_seq => {
                slot.installed_seq = ticket.seq;
                if slot.current.as_ref().is_some_and(|c| c.grid == v.grid) {
                    Ok(Installed::Same)
                } else {
                    slot.current = Some(Arc::new(v));
                    Ok(Installed::New)
                }
            }
            Some(_) => Err(Refused::Superseded),
            None => Ok(Installed::Nothing),
        };
        if slot.current.is_none() && slot.pending == 0 {
            s.maps.remove(&ticket.map_id);
        }
        drop(s);
        if result == Ok(Installed::New) {
            self.changed(Trigger::Map(ticket.map_id.clone()));
        }
        result
    }

    /// Takes a payload whose grid equals the installed version's without building it: the
    /// installed version stays, as [`World::map_built`] would keep it for an equal grid.
    /// Compared and recorded under one lock, so a different version installed meanwhile
    /// cannot be taken for this payload. Returns false, changing nothing, when no version is
    /// installed, the grids differ or a newer payload was installed already: the payload is
    /// then built and handed to [`World::map_built`].
    pub fn map_unchanged(&self, ticket: &MapTicket, grid: &OccupancyGrid) -> bool {
        let mut s = self.lock();
        let Some(slot) = s.maps.get_mut(&ticket.map_id) else { return false };
        if ticket.seq <= slot.installed_seq || !slot.current.as_ref().is_some_and(|c| *c.grid == *grid) {
            return false;
        }
        slot.pending = slot.pending.saturating_sub(1);
        slot.installed_seq = ticket.seq;
        true
    }

    /// Removes a map (a delete on `{p}/maps/{id}`). Builds in flight for it are dropped when
    /// they finish. Obstacles on it are kept: they are keyed by map and may outlive it.
    pub fn remove_map(&self, map_id: &str) -> bool {
        let removed = self.lock().maps.remove(map_id).is_some_and(|s| s.current.is_some());
        if removed {
            self.changed(Trigger::Map(map_id.to_string()));
        }
        removed
    }

    /// The current version of a map.
    pub fn map(&self, map_id: &str) -> Option<Arc<MapVersion>> {
        self.lock().maps.get(map_id).and_then(|s| s.current.clone())
    }

    /// The current version number of a map.
    pub fn map_version(&self, map_id: &str) -> Option<u64> {
        self.map(map_id).map(|m| m.version)
    }

    /// Ids of the maps held, sorted.
    pub fn map_ids(&self) -> Vec<String> {
        let s = self.lock();
        let mut ids: Vec<String> = s.maps.iter().filter(|(_, v)| v.current.is_some()).map(|(k, _)| k.clone()).collect();
        ids.sort();
        ids
    }
}
