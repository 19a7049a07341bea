//! The checkpoint store of one stage: an iceoryx2 blackboard (`octoftc/checkpoint/<stage>`)
//! that the supervisor creates before it spawns the stage and keeps for the whole run, so that
//! what a stage wrote outlives the stage.
//!
//! Keys: two slots (`frame % 2`) per process incarnation (`incarnation · 2 + slot`; the first
//! process is incarnation 0, its `n`-th restart incarnation `n`). A blackboard entry has a
//! single writer handle, and a SIGKILLed writer never gives its handle back (iceoryx2's
//! dead-node cleanup frees the writer port, not the entry handles), so every incarnation
//! writes its own keys and reads those of the incarnations before it.

use iceoryx2::port::writer::EntryHandleMut;
use iceoryx2::prelude::*;
use shared_types::messages::Stage;
use shared_types::messages::checkpoint::Checkpoint;

use super::{Bus, BusError};

/// The blackboard's key type.
type Key = u64;

/// The store's service name for `stage`.
pub fn checkpoint_topic(stage: Stage) -> String {
    format!("octoftc/checkpoint/{}", stage.name())
}

/// The key of `slot` (0 or 1) of `incarnation`.
fn key(incarnation: u32, slot: usize) -> Key {
    u64::from(incarnation) * 2 + slot as u64
}

/// The supervisor's side: keeps a stage's store alive.
pub struct CheckpointStore {
    _service: iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, Key>,
}

impl std::fmt::Debug for CheckpointStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CheckpointStore").finish_non_exhaustive()
    }
}

impl CheckpointStore {
    /// Creates `stage`'s store with the slots of `incarnations` processes (the first one plus
    /// every restart the run allows).
    pub fn create(bus: &Bus, stage: Stage, incarnations: u32) -> Result<Self, BusError> {
        let topic = checkpoint_topic(stage);
        let name = super::service_name(&topic)?;
        let mut builder = bus
            .node()
            .service_builder(&name)
            .blackboard_creator::<Key>()
            .max_readers(4)
            .max_nodes(8);
        for incarnation in 0..incarnations.max(1) {
            for slot in 0..2 {
                builder = builder.add::<Checkpoint>(key(incarnation, slot), Checkpoint::default());
            }
        }
        let service = builder
            .create()
            .map_err(|source| BusError::CreateStore { topic, source })?;
        Ok(Self { _service: service })
    }
}

/// A stage's side: the checkpoints its predecessors left, and its own two slots.
pub struct CheckpointSlots {
    _writer: iceoryx2::port::writer::Writer<ipc::Service, Key>,
    slots: [EntryHandleMut<ipc::Service, Key, Checkpoint>; 2],
    /// What the earlier incarnations wrote (both slots of each), oldest first.
    inherited: Vec<Checkpoint>,
}

impl std::fmt::Debug for CheckpointSlots {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CheckpointSlots")
            .field("inherited", &self.inherited.len())
            .finish_non_exhaustive()
    }
}

impl CheckpointSlots {
    /// Opens `stage`'s store as process `incarnation`: reads what the earlier incarnations
    /// wrote and takes this incarnation's two slots for writing.
    pub fn open(bus: &Bus, stage: Stage, incarnation: u32) -> Result<Self, BusError> {
        let topic = checkpoint_topic(stage);
        let name = super::service_name(&topic)?;
        let service = bus
            .node()
            .service_builder(&name)
            .blackboard_opener::<Key>()
            .open()
            .map_err(|source| BusError::OpenStore {
                topic: topic.clone(),
                source,
            })?;
        let mut inherited = Vec::new();
        if incarnation > 0 {
            let reader =
                service
                    .reader_builder()
                    .create()
                    .map_err(|source| BusError::StoreReader {
                        topic: topic.clone(),
                        source,
                    })?;
            for earlier in 0..incarnation {
                for slot in 0..2 {
                    let entry =
                        reader
                            .entry::<Checkpoint>(&key(earlier, slot))
                            .map_err(|source| BusError::StoreEntry {
                                topic: topic.clone(),
                                key: key(earlier, slot),
                                source: Box::new(source.into()),
                            })?;
                    inherited.push(*entry.get());
                }
            }
        }
        let writer = service
            .writer_builder()
            .create()
            .map_err(|source| BusError::StoreWriter {
                topic: topic.clone(),
                source,
            })?;
        let entry = |slot| {
            writer
                .entry::<Checkpoint>(&key(incarnation, slot))
                .map_err(|source| BusError::StoreEntry {
                    topic: topic.clone(),
                    key: key(incarnation, slot),
                    source: Box::new(source.into()),
                })
        };
        let slots = [entry(0)?, entry(1)?];
        Ok(Self {
            _writer: writer,
            slots,
            inherited,
        })
    }

    /// What the earlier incarnations wrote.
    pub fn inherited(&self) -> &[Checkpoint] {
        &self.inherited
    }

    /// Writes `checkpoint` into the slot of its frame.
    pub fn write(&self, checkpoint: Checkpoint) {
        self.slots[(checkpoint.frame % 2) as usize].update_with_copy(checkpoint);
    }
}
