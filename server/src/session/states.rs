//! GetWorldStates: each world's bodies in world coordinates, read between
//! ticks under the session's lock.

use uavsim::WORLD_STATE_SIZE;

use super::Session;
use crate::error::{Error, Reason, Result};

impl Session {
    /// The last completed tick and [`WORLD_STATE_SIZE`] values per world
    /// (see [`uavsim::Batch::world_states`]), for an agent of the session.
    /// Refused while a tick of this session runs on rayon's pool.
    pub fn world_states(&self, agent_id: &str) -> Result<(u64, Vec<f64>)> {
        let st = self.lock();
        self.check_open(&st)?;
        self.role_of(&st, agent_id)?;
        let Some(batch) = st.batch.as_ref() else {
            return Err(Error::refused(
                Reason::TickConflict,
                format!(
                    "a tick of session {} is running; ask again when it completes",
                    self.id
                ),
            ));
        };
        let mut out = Vec::with_capacity(self.num_worlds * WORLD_STATE_SIZE);
        batch.world_states(&mut out);
        Ok((self.meta.ticks(), out))
    }
}
