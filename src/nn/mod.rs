//! Neural-network layers on flat parameter vectors, with forward passes and
//! vector–Jacobian products batched over rollouts: the policies of the
//! vision-in-the-loop systems (thesis §5.3.1, appendix B.1.4–B.1.6), whose
//! weights θ are the design parameters RADIUM samples.
