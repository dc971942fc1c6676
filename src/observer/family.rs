//! The hybrid NDOB as an observer family: [`Observer`] in the simulator's flow,
//! [`DiscreteObserver`] on a controller clock and in the component.

use super::{
    DiscreteObserver, Discretization, FlowObserver, Ndob, Observer, ObserverFamily, SampledObserver,
};
use crate::model::Model;

/// The hybrid NDOB as an observer family: [`Observer`] in the flow, [`DiscreteObserver`] on a
/// clock.
impl<const N: usize> ObserverFamily<N> for Ndob {
    fn name(&self) -> &str {
        "hybrid NDOB"
    }

    fn flow(
        &self,
        model: &Model<N>,
        disturbances: &[crate::disturbance::Disturbance<N>],
        error_weight: f64,
    ) -> Option<Box<dyn FlowObserver<N>>> {
        Some(Box::new(Observer::new(
            *self,
            error_weight,
            model,
            disturbances,
        )))
    }

    fn sampled(
        &self,
        model: &Model<N>,
        disturbances: &[crate::disturbance::Disturbance<N>],
        discretization: Discretization,
    ) -> Box<dyn SampledObserver<N>> {
        Box::new(DiscreteObserver::new(
            *self,
            discretization,
            model,
            disturbances,
        ))
    }
}
