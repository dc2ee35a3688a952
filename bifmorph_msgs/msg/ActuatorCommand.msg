# Force the controller answers a SensorSample with. Nondimensional as in the
# paper (force nondimensionalised like the panel's load; w = W/h; x = X/l).

# law: how the force was produced
uint8 LAW_FEEDBACK=0        # f from the feedback law
uint8 LAW_CUT=1             # feedback disabled: zero force
uint8 LAW_REJECTED_INPUT=2  # non-finite sample: zero force
uint8 LAW_KICK=3            # feedback law plus kick force
uint8 LAW_MOVING=4          # sample from another station than the gains': zero force at the
                            # gains' station, where the plant moves

std_msgs/Header header
uint64 step                 # the SensorSample.step this command answers (count)
float64 force               # force applied at x_a, after saturation (nondimensional)
float64 requested_force     # force before saturation (nondimensional)
bool saturated              # true when |requested_force| exceeded the force limit
float64 a                   # linear gain that produced it (nondimensional force per unit w)
float64 b                   # slope gain (nondimensional force per unit w')
float64 beta                # cubic gain (nondimensional force per unit w^3)
float64 gamma               # quintic gain (nondimensional force per unit w^5)
uint32 gains_sequence       # FeedbackGains.sequence of those gains (count)
uint8 law                   # one of LAW_* above
float64 station_position 0.5  # x of the station whose actuator applies the force
                            # (nondimensional, X/l); the plant moves to it (one of its
                            # stations); 0.5 in bags recorded before stations
