//! A type-keyed store of reusable buffers: the model's [`ModelData`](super::model::ModelData)
//! of every number type an algorithm is run on, and the closed forms' f64 work vectors.
//!
//! The derivative callbacks run the model at every collocation point on several dual types
//! (second-order duals of q and u, first-order of q, …). Each caller takes the buffers of its
//! type out of the workspace, uses them and puts them back: a buffer taken twice (a nested
//! use of the same type) is simply a fresh one, so the store is never wrong, only sometimes
//! slower. The transcription keeps one workspace per thread, between callbacks.

use std::any::{Any, TypeId};

/// Reusable buffers of any type (see the module's documentation).
#[derive(Default)]
pub struct Workspace(Vec<(TypeId, Box<dyn Any + Send>)>);

impl Workspace {
    /// The kept `T` (or a new default one); give it back with [`Workspace::put`].
    pub fn take<T: Default + Send + 'static>(&mut self) -> Box<T> {
        let id = TypeId::of::<T>();
        match self.0.iter().position(|(t, _)| *t == id) {
            Some(k) => self
                .0
                .swap_remove(k)
                .1
                .downcast::<T>()
                .unwrap_or_else(|_| unreachable!("the entry of a TypeId holds that type")),
            None => Box::default(),
        }
    }

    /// Keeps `t` for the next [`Workspace::take`] of its type.
    pub fn put<T: Send + 'static>(&mut self, t: Box<T>) {
        self.0.push((TypeId::of::<T>(), t));
    }

    /// The kept `T`, left in place (made on first use): for buffers that are not needed
    /// while another of the workspace's is out.
    pub fn get<T: Default + Send + 'static>(&mut self) -> &mut T {
        let id = TypeId::of::<T>();
        let k = match self.0.iter().position(|(t, _)| *t == id) {
            Some(k) => k,
            None => {
                self.0.push((id, Box::<T>::default()));
                self.0.len() - 1
            }
        };
        self.0[k]
            .1
            .downcast_mut::<T>()
            .unwrap_or_else(|| unreachable!("the entry of a TypeId holds that type"))
    }

    /// Number of buffers kept.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether no buffer is kept.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Workspace({} buffers)", self.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_put_back_is_the_one_taken_next() {
        let mut w = Workspace::default();
        let mut a = w.take::<Vec<f64>>();
        assert!(a.is_empty());
        a.extend([1.0, 2.0]);
        // taken again while out: a fresh one
        assert!(w.take::<Vec<f64>>().is_empty());
        let ptr = a.as_ptr();
        w.put(a);
        let b = w.take::<Vec<f64>>();
        assert_eq!((b.as_ptr(), b.len()), (ptr, 2));
        assert!(w.take::<Vec<u8>>().is_empty());
    }
}
