//! The FMU state: `fmi2GetFMUstate`, `fmi2SetFMUstate`, `fmi2FreeFMUstate` (a boxed copy of the instance's
//! core), and the serialization functions this FMU does not support (`canSerializeFMUstate="false"`).

use super::{unsupported, with};
use crate::error::FmuError;
use crate::fmi2::types::*;
use crate::fmi2::{mask, Snapshot, SNAPSHOT_MAGIC};
use crate::model::FmuModel;
use std::ptr;

const NOT_SERIALIZABLE: &str = "canSerializeFMUstate=\"false\"";

/// `fmi2GetFMUstate`: a copy of the instance's state (model, state-machine state and time); `*state` not
/// NULL reuses that FMU state.
pub unsafe fn get_fmu_state<M: FmuModel>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    let body = |inst: &mut crate::fmi2::Instance<M>| {
        if state.is_null() {
            return Err(FmuError::Null("the FMUstate pointer"));
        }
        // SAFETY: non-null, and by the FMI contract a valid, writable place for one pointer.
        let place = unsafe { &mut *state };
        if place.is_null() {
            let snap = Box::new(Snapshot {
                magic: SNAPSHOT_MAGIC,
                core: inst.core.clone(),
            });
            *place = Box::into_raw(snap) as fmi2FMUstate;
        } else {
            // SAFETY: by the FMI contract, a non-null `*state` is an FMU state this FMU returned.
            unsafe { Snapshot::<M>::from_ptr(*place)? }.core = inst.core.clone();
        }
        Ok(Status::Ok)
    };
    // SAFETY: the FMI contract of the caller is `with`'s for `c`.
    unsafe { with::<M>(c, "fmi2GetFMUstate", mask::ALL, body) }
}

pub unsafe fn set_fmu_state<M: FmuModel>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    let body = |inst: &mut crate::fmi2::Instance<M>| {
        // SAFETY: by the FMI contract, `state` is an FMU state this FMU returned (checked as far as it can be).
        let snap = unsafe { Snapshot::<M>::from_ptr(state)? };
        inst.core = snap.core.clone();
        Ok(Status::Ok)
    };
    // SAFETY: the FMI contract of the caller is `with`'s for `c`.
    unsafe { with::<M>(c, "fmi2SetFMUstate", mask::ALL, body) }
}

pub unsafe fn free_fmu_state<M: FmuModel>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    let body = |_: &mut crate::fmi2::Instance<M>| {
        if state.is_null() {
            return Err(FmuError::Null("the FMUstate pointer"));
        }
        // SAFETY: non-null, and by the FMI contract a valid, writable place for one pointer.
        let place = unsafe { &mut *state };
        if place.is_null() {
            return Ok(Status::Ok);
        }
        // SAFETY: by the FMI contract, an FMU state this FMU returned and did not free.
        let snap = unsafe { Snapshot::<M>::from_ptr(*place)? };
        snap.magic = 0;
        // SAFETY: the `Box::into_raw` of `get_fmu_state`, released once: the magic is cleared above and
        // the importer's pointer is set to NULL below; `snap` is not used after this.
        drop(unsafe { Box::from_raw(snap as *mut Snapshot<M>) });
        *place = ptr::null_mut();
        Ok(Status::Ok)
    };
    // SAFETY: the FMI contract of the caller is `with`'s for `c`.
    unsafe { with::<M>(c, "fmi2FreeFMUstate", mask::ALL, body) }
}

pub unsafe fn serialized_fmu_state_size<M: FmuModel>(
    c: fmi2Component,
    _state: fmi2FMUstate,
    _size: *mut usize,
) -> fmi2Status {
    // SAFETY: the FMI contract of the caller is `unsupported`'s for `c`; the pointers are not used.
    unsafe { unsupported::<M>(c, "fmi2SerializedFMUstateSize", NOT_SERIALIZABLE) }
}

pub unsafe fn serialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    _state: fmi2FMUstate,
    _bytes: *mut fmi2Byte,
    _size: usize,
) -> fmi2Status {
    // SAFETY: the FMI contract of the caller is `unsupported`'s for `c`; the pointers are not used.
    unsafe { unsupported::<M>(c, "fmi2SerializeFMUstate", NOT_SERIALIZABLE) }
}

pub unsafe fn deserialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    _bytes: *const fmi2Byte,
    _size: usize,
    _state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: the FMI contract of the caller is `unsupported`'s for `c`; the pointers are not used.
    unsafe { unsupported::<M>(c, "fmi2DeSerializeFMUstate", NOT_SERIALIZABLE) }
}
