
// ---------------------------------------------------------------- state (the engine's integers)
int32_t x = X0;       // cm
int32_t y = Y0;       // cm
int32_t th = TH0;     // 0.01 rad
int32_t v = V0;       // cm per time step (constant in the paper preset)
int32_t t = T0;       // current scenario time step
int act = NACT - 1;   // last chosen action
bool collided = false;
bool off = false;
bool reached = false;

broadcast chan begin, chooseEgo, update;
hybrid clock D;       // accumulated distance to the goal (the paper's cost)
hybrid clock reward;  // -D: maximised by the reach strategies
clock time;           // global time (one time unit = one scenario step)

double i2d(const int32_t i) { return i / SCALE; }
int32_t d2i(const double d) { return fint(d * SCALE); }

// ---------------------------------------------------------------- dynamics and guard
int32_t next_theta(const int a) { return th + K * YAW[a]; }

bool can_act(const int a) {
    int32_t d = next_theta(a) - THETA0;
    return d <= WINDOW && -d <= WINDOW;
}

void step(const int a) {
    int j;
    double rv, ro;
    for (j = 0; j < K; j++) {
        th = th + YAW[a];
        rv = v / 100.0;
        ro = th / 100.0;
        x = x + fint(rv * cos(ro) * 100.0);
        y = y + fint(rv * sin(ro) * 100.0);
        t = t + 1;
    }
}

// ---------------------------------------------------------------- geometry on doubles (cm)
double orient(double ax, double ay, double bx, double by, double cx, double cy) {
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
}

bool on_seg(double ax, double ay, double bx, double by, double px, double py) {
    return fmin(ax, bx) <= px && px <= fmax(ax, bx) && fmin(ay, by) <= py && py <= fmax(ay, by);
}

// closed segments p1p2 and p3p4 meet (touching counts)
bool seg_meet(double x1, double y1, double x2, double y2, double x3, double y3, double x4, double y4) {
    double d1 = orient(x3, y3, x4, y4, x1, y1);
    double d2 = orient(x3, y3, x4, y4, x2, y2);
    double d3 = orient(x1, y1, x2, y2, x3, y3);
    double d4 = orient(x1, y1, x2, y2, x4, y4);
    if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return true;
    if (d1 == 0 && on_seg(x3, y3, x4, y4, x1, y1)) return true;
    if (d2 == 0 && on_seg(x3, y3, x4, y4, x2, y2)) return true;
    if (d3 == 0 && on_seg(x1, y1, x2, y2, x3, y3)) return true;
    if (d4 == 0 && on_seg(x1, y1, x2, y2, x4, y4)) return true;
    return false;
}

// the ego rectangle's corners (cm): rear-right, front-right, front-left, rear-left (counter-clockwise)
void ego_corners(double &cx[4], double &cy[4]) {
    double c = cos(th * 0.01), s = sin(th * 0.01);
    double hl = 0.5 * EGO_LEN, hw = 0.5 * EGO_WID;
    double lx[4] = {-hl, hl, hl, -hl};
    double ly[4] = {-hw, -hw, hw, hw};
    int k;
    for (k = 0; k < 4; k++) {
        cx[k] = x + (c * lx[k] - s * ly[k]) * 100.0;
        cy[k] = y + (s * lx[k] + c * ly[k]) * 100.0;
    }
}

bool in_quad(double &cx[4], double &cy[4], double px, double py) {
    int k;
    for (k = 0; k < 4; k++) {
        if (orient(cx[k], cy[k], cx[(k + 1) % 4], cy[(k + 1) % 4], px, py) < 0) return false;
    }
    return true;
}

// the segment meets the filled rectangle
bool seg_hits_rect(double &cx[4], double &cy[4], double ax, double ay, double bx, double by) {
    int k;
    if (in_quad(cx, cy, ax, ay) || in_quad(cx, cy, bx, by)) return true;
    for (k = 0; k < 4; k++) {
        if (seg_meet(ax, ay, bx, by, cx[k], cy[k], cx[(k + 1) % 4], cy[(k + 1) % 4])) return true;
    }
    return false;
}

// offroad: some road boundary segment meets the ego rectangle, or its centre is outside the area
bool offroad() {
    double cx[4], cy[4];
    bool inside = false;
    double px = x, py = y, x1, y1, x2, y2;
    int32_t e;
    ego_corners(cx, cy);
    for (e = 0; e < NSEG; e++) {
        x1 = SEG[e][0]; y1 = SEG[e][1]; x2 = SEG[e][2]; y2 = SEG[e][3];
        if (seg_hits_rect(cx, cy, x1, y1, x2, y2)) return true;
        if ((y1 > py) != (y2 > py)) {
            if (px < x1 + (py - y1) * (x2 - x1) / (y2 - y1)) inside = !inside;
        }
    }
    return !inside;
}

// #include "circles.c"

// the ego against obstacle o of the current time step
bool check_collision(const int32_t o) {
    int32_t ex[2], ey[2], ox[2], oy[2];
    int idx = t - T0;
    circle_centres(x, y, th, EGO_L, EGO_W, ex, ey);
    circle_centres(OBS[idx][o][0], OBS[idx][o][1], OBS[idx][o][2], OBS[idx][o][3], OBS[idx][o][4], ox, oy);
    return circles_meet(ex, ey, ox, oy, THRESHOLD);
}

// collide: the ego's two circles against every obstacle present at the current time step
bool collide() {
    int o;
    int idx = t - T0;
    if (idx < 0 || idx >= NT) return false;
    for (o = 0; o < MAXO; o++) {
        if (OBS[idx][o][3] != ABSENT && check_collision(o)) return true;
    }
    return false;
}

// ---------------------------------------------------------------- goal
// point (cm) in the goal polygon g: on an edge or odd ray crossings
bool in_goal_polygon(const int g, double px, double py) {
    bool inside = false;
    int32_t e;
    double x1, y1, x2, y2;
    for (e = GOAL_E0[g]; e < GOAL_E0[g] + GOAL_NE[g]; e++) {
        x1 = GOAL_SEG[e][0]; y1 = GOAL_SEG[e][1]; x2 = GOAL_SEG[e][2]; y2 = GOAL_SEG[e][3];
        if (orient(x1, y1, x2, y2, px, py) == 0 && on_seg(x1, y1, x2, y2, px, py)) return true;
        if ((y1 > py) != (y2 > py)) {
            if (px < x1 + (py - y1) * (x2 - x1) / (y2 - y1)) inside = !inside;
        }
    }
    return inside;
}

bool goal_state(const int g) {
    double diff;
    if (t < GOAL_T[g][0] || t > GOAL_T[g][1]) return false;
    if (GOAL_HAS_V[g] && (v < GOAL_V[g][0] || v > GOAL_V[g][1])) return false;
    if (GOAL_HAS_O[g]) {
        if (GOAL_O[g][1] < 0) return false;
        diff = fmod(th * 0.01 - GOAL_O[g][0], TWO_PI);
        diff = atan2(sin(diff), cos(diff));
        if (diff < 0 || diff > GOAL_O[g][1]) return false;
    }
    if (GOAL_KIND[g] == 1) return in_goal_polygon(g, x, y);
    if (GOAL_KIND[g] == 2) return GOAL_CIRC[g][2] >= hypot(x * 0.01 - GOAL_CIRC[g][0], y * 0.01 - GOAL_CIRC[g][1]);
    return true;
}

bool goal() {
    int g;
    for (g = 0; g < NGOAL; g++) {
        if (goal_state(g)) return true;
    }
    return false;
}

double point_seg_dist(double px, double py, double x1, double y1, double x2, double y2) {
    double dx = x2 - x1, dy = y2 - y1;
    double l2 = dx * dx + dy * dy;
    double u = 0.0;
    if (l2 > 0) u = fmax(0.0, fmin(1.0, ((px - x1) * dx + (py - y1) * dy) / l2));
    return hypot(px - (x1 + u * dx), py - (y1 + u * dy));
}

// distance (m) from the ego position to the goal positions (0 inside, 0 without a position)
double dist_goal() {
    double best = 1e12, d;
    bool any = false;
    int g;
    int32_t e;
    for (g = 0; g < NGOAL; g++) {
        if (GOAL_KIND[g] == 1) {
            any = true;
            if (in_goal_polygon(g, x, y)) return 0.0;
            for (e = GOAL_E0[g]; e < GOAL_E0[g] + GOAL_NE[g]; e++) {
                d = point_seg_dist(x, y, GOAL_SEG[e][0], GOAL_SEG[e][1], GOAL_SEG[e][2], GOAL_SEG[e][3]) / 100.0;
                best = fmin(best, d);
            }
        } else if (GOAL_KIND[g] == 2) {
            any = true;
            d = fmax(0.0, hypot(x * 0.01 - GOAL_CIRC[g][0], y * 0.01 - GOAL_CIRC[g][1]) - GOAL_CIRC[g][2]);
            best = fmin(best, d);
        }
    }
    if (!any) return 0.0;
    return best;
}

// the update edge: apply the chosen action, record the flags at the new time step
void apply_update() {
    step(act);
    collided = collide();
    off = offroad();
    reached = goal();
}
