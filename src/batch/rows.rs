//! [`RowEdits`]: the drones whose data the host changed one at a time since the last
//! upload (a reset writes a drone's whole row of state, metrics and status; a hold
//! changes only its status), so that a device backend uploads those rows and nothing
//! else.

/// What the host did to one drone since the last upload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowEdit {
    /// The host wrote the drone's whole row (state, metrics, status): its host row is
    /// current and the device's must be replaced by it.
    Row,
    /// Hold the drone ([`Status::Done`](super::Status::Done)) if it is still running;
    /// its host row may be stale, so the device applies the rule to its own status.
    Hold,
}

/// The per-drone edits waiting for an upload, in the order drones were first edited.
/// A `Row` supersedes an earlier `Hold`; a later hold of a `Row` drone is applied to
/// the (current) host row, so each drone has one edit.
#[derive(Clone, Debug, Default)]
pub struct RowEdits {
    /// Per drone: 0 none, 1 [`RowEdit::Row`], 2 [`RowEdit::Hold`] (sized on first use).
    mark: Vec<u8>,
    /// The drones with an edit.
    list: Vec<u32>,
}

impl RowEdits {
    /// The edit of drone `i`, if any.
    pub fn get(&self, i: usize) -> Option<RowEdit> {
        match self.mark.get(i) {
            Some(1) => Some(RowEdit::Row),
            Some(2) => Some(RowEdit::Hold),
            _ => None,
        }
    }

    /// Records `edit` for drone `i` of a batch of `drones` (a `Row` replaces a `Hold`;
    /// a `Hold` never replaces a `Row`).
    pub(crate) fn set(&mut self, i: usize, drones: usize, edit: RowEdit) {
        if self.mark.len() != drones {
            self.mark = vec![0; drones];
            self.list.clear();
        }
        let code = match edit {
            RowEdit::Row => 1,
            RowEdit::Hold => 2,
        };
        match self.mark[i] {
            0 => {
                self.mark[i] = code;
                self.list.push(i as u32);
            }
            2 if code == 1 => self.mark[i] = 1,
            _ => {}
        }
    }

    /// The drones with an edit and their edits, in the order they were first edited.
    pub fn iter(&self) -> impl Iterator<Item = (usize, RowEdit)> + '_ {
        self.list.iter().filter_map(|&i| self.get(i as usize).map(|e| (i as usize, e)))
    }

    /// Number of drones with an edit.
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// No edit waits.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Forgets every edit (after an upload; only the GPU backend uploads).
    #[cfg_attr(not(feature = "gpu"), allow(dead_code))]
    pub(crate) fn clear(&mut self) {
        for &i in &self.list {
            self.mark[i as usize] = 0;
        }
        self.list.clear();
    }
}
