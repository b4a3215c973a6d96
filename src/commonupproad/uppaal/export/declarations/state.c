
// ---------------------------------------------------------------- state (the engine's integers)
int32_t q[NQ] = Q0;      // the engine's state vector: ego fixed point, then (s cm, v cm/s) per opponent
int t = 0;               // game time (periods); scenario time step T0 + t * K
int act = 0;             // the controller's last action
int omove[NOPPX];        // the opponents' last choices (index into OPP_ACC)
bool collided = false;   // collide held at some time step of the last period
bool off = false;        // offroad held at some time step of the last period
bool reached = false;    // the goal held at some time step of the last period
bool reached_safe = false;  // ... at a time step with nothing unsafe before it in the period
bool blocked = false;    // no action was allowed

broadcast chan begin, chooseEgo, chooseOpp, update;
hybrid clock D;          // accumulated distance to the goal (the paper's cost)
hybrid clock reward;     // -D: maximised by the reach strategies
clock time;              // global time (one time unit = one period)
