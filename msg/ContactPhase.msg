# One phase of a contact sequence: a time interval with a fixed set of contacts.

# Length of the phase (s, > 0). The switching times are the cumulative durations.
float64 duration
# Names from ContactPlan.contacts that can carry a wrench during this phase;
# empty = flight phase (only gravity acts).
string[] active_contacts
