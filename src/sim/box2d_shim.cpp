// tinyq simulator — Box2D 2.4 behind the C interface of box2d_shim.h. The only C++ file:
// everything else in the simulator is C. Box2D itself does not throw; allocation failure
// of our own objects is caught and reported as TQ_ERR_NOMEM.
#include "box2d_shim.h"

#include <box2d/box2d.h>

#include <cmath>
#include <new>

namespace {

class Listener final : public b2ContactListener {
public:
    Listener(tq_b2_contact_fn fn, void *ctx) : fn_(fn), ctx_(ctx) {}
    void BeginContact(b2Contact *c) override { report(c, 1); }
    void EndContact(b2Contact *c) override { report(c, 0); }

private:
    void report(b2Contact *c, int begin)
    {
        if (!fn_)
            return;
        uintptr_t a = c->GetFixtureA()->GetBody()->GetUserData().pointer;
        uintptr_t b = c->GetFixtureB()->GetBody()->GetUserData().pointer;
        fn_(ctx_, a, b, begin);
    }
    tq_b2_contact_fn fn_;
    void *ctx_;
};

b2Body *body(tq_b2_body *b) { return reinterpret_cast<b2Body *>(b); }
const b2Body *body(const tq_b2_body *b) { return reinterpret_cast<const b2Body *>(b); }

} // namespace

struct tq_b2_world {
    b2World world{b2Vec2(0.0f, 0.0f)};
    Listener listener;
    tq_b2_world(tq_b2_contact_fn fn, void *ctx) : listener(fn, ctx)
    {
        world.SetContactListener(&listener);
        world.SetAllowSleeping(true);
    }
};

extern "C" {

tq_b2_fixture_def tq_b2_default_fixture(void)
{
    b2FixtureDef d;
    tq_b2_fixture_def f;
    f.density = d.density;
    f.friction = d.friction;
    f.restitution = d.restitution;
    f.sensor = d.isSensor ? 1 : 0;
    f.category = d.filter.categoryBits;
    f.mask = d.filter.maskBits;
    return f;
}

tq_status tq_b2_world_create(tq_b2_world **out, tq_b2_contact_fn fn, void *ctx)
{
    if (!out)
        return TQ_ERR_ARG;
    *out = new (std::nothrow) tq_b2_world(fn, ctx);
    return *out ? TQ_OK : TQ_ERR_NOMEM;
}

void tq_b2_world_destroy(tq_b2_world *w)
{
    if (!w)
        return;
    // ~b2World frees bodies without contact callbacks; unhook anyway so none can arrive
    w->world.SetContactListener(nullptr);
    delete w;
}

tq_status tq_b2_world_step(tq_b2_world *w, double dt, int vel_iters, int pos_iters)
{
    if (!w || !std::isfinite(dt) || dt <= 0.0 || vel_iters < 1 || pos_iters < 1)
        return TQ_ERR_ARG;
    if (w->world.IsLocked())
        return TQ_ERR_STATE;
    w->world.Step(static_cast<float>(dt), vel_iters, pos_iters);
    return TQ_OK;
}

tq_status tq_b2_body_create(tq_b2_world *w, int dynamic, double x, double y, double angle,
                            uintptr_t user, tq_b2_body **out)
{
    if (!w || !out || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(angle))
        return TQ_ERR_ARG;
    if (w->world.IsLocked())
        return TQ_ERR_STATE;
    b2BodyDef d;
    d.type = dynamic ? b2_dynamicBody : b2_staticBody;
    d.position.Set(static_cast<float>(x), static_cast<float>(y));
    d.angle = static_cast<float>(angle);
    d.userData.pointer = user;
    *out = reinterpret_cast<tq_b2_body *>(w->world.CreateBody(&d));
    return *out ? TQ_OK : TQ_ERR_BACKEND;
}

tq_status tq_b2_body_add_polygon(tq_b2_body *b, const double *xy, int n,
                                 const tq_b2_fixture_def *def)
{
    if (!b || !xy || !def || n < 3 || n > b2_maxPolygonVertices)
        return TQ_ERR_ARG;
    b2Vec2 v[b2_maxPolygonVertices];
    for (int i = 0; i < n; i++) {
        if (!std::isfinite(xy[2 * i]) || !std::isfinite(xy[2 * i + 1]))
            return TQ_ERR_ARG;
        v[i].Set(static_cast<float>(xy[2 * i]), static_cast<float>(xy[2 * i + 1]));
    }
    // b2PolygonShape::Set asserts (or silently substitutes a box) on a degenerate hull and
    // reports nothing, so reject zero-area input first.
    double area2 = 0.0;
    for (int i = 0; i < n; i++) {
        const b2Vec2 &p = v[i], &q = v[(i + 1) % n];
        area2 += static_cast<double>(p.x) * q.y - static_cast<double>(q.x) * p.y;
    }
    if (std::fabs(area2) < 1e-9)
        return TQ_ERR_ARG;
    b2PolygonShape shape;
    shape.Set(v, n);
    b2FixtureDef fd;
    fd.shape = &shape;
    fd.density = static_cast<float>(def->density);
    fd.friction = static_cast<float>(def->friction);
    fd.restitution = static_cast<float>(def->restitution);
    fd.isSensor = def->sensor != 0;
    fd.filter.categoryBits = def->category;
    fd.filter.maskBits = def->mask;
    if (body(b)->GetWorld()->IsLocked())
        return TQ_ERR_STATE;
    return body(b)->CreateFixture(&fd) ? TQ_OK : TQ_ERR_BACKEND;
}

tq_status tq_b2_body_polygon(const tq_b2_body *b, int fixture, double *xy, int *n)
{
    if (!b || !xy || !n || fixture < 0)
        return TQ_ERR_ARG;
    // Box2D prepends fixtures to the body's list: the last created comes first
    int count = 0;
    for (const b2Fixture *f = body(b)->GetFixtureList(); f; f = f->GetNext())
        count++;
    if (fixture >= count)
        return TQ_ERR_ARG;
    const b2Fixture *f = body(b)->GetFixtureList();
    for (int k = count - 1; k > fixture; k--)
        f = f->GetNext();
    if (f->GetType() != b2Shape::e_polygon)
        return TQ_ERR_ARG;
    const b2PolygonShape *s = static_cast<const b2PolygonShape *>(f->GetShape());
    *n = s->m_count;
    for (int i = 0; i < s->m_count; i++) {
        xy[2 * i] = s->m_vertices[i].x;
        xy[2 * i + 1] = s->m_vertices[i].y;
    }
    return TQ_OK;
}

void tq_b2_body_get(const tq_b2_body *b, tq_b2_body_state *s)
{
    const b2Body *p = body(b);
    const b2Vec2 &pos = p->GetPosition();
    const b2Vec2 &v = p->GetLinearVelocity();
    s->x = pos.x;
    s->y = pos.y;
    s->angle = p->GetAngle();
    s->vx = v.x;
    s->vy = v.y;
    s->omega = p->GetAngularVelocity();
}

double tq_b2_body_mass(const tq_b2_body *b) { return body(b)->GetMass(); }

void tq_b2_body_world_vector(const tq_b2_body *b, double lx, double ly, double out[2])
{
    b2Vec2 v = body(b)->GetWorldVector(b2Vec2(static_cast<float>(lx), static_cast<float>(ly)));
    out[0] = v.x;
    out[1] = v.y;
}

void tq_b2_body_apply_force(tq_b2_body *b, double fx, double fy, int wake)
{
    body(b)->ApplyForceToCenter(b2Vec2(static_cast<float>(fx), static_cast<float>(fy)),
                                wake != 0);
}

tq_status tq_b2_revolute_create(tq_b2_world *w, tq_b2_body *a, tq_b2_body *b,
                                const tq_b2_revolute_def *def, tq_b2_joint **out)
{
    if (!w || !a || !b || !def || !out)
        return TQ_ERR_ARG;
    if (w->world.IsLocked())
        return TQ_ERR_STATE;
    b2RevoluteJointDef d;
    d.bodyA = body(a);
    d.bodyB = body(b);
    d.localAnchorA.Set(static_cast<float>(def->anchor_a[0]), static_cast<float>(def->anchor_a[1]));
    d.localAnchorB.Set(static_cast<float>(def->anchor_b[0]), static_cast<float>(def->anchor_b[1]));
    d.referenceAngle = 0.0f;
    d.collideConnected = false;
    d.enableMotor = def->enable_motor != 0;
    d.enableLimit = def->enable_limit != 0;
    d.maxMotorTorque = static_cast<float>(def->max_motor_torque);
    d.motorSpeed = static_cast<float>(def->motor_speed);
    d.lowerAngle = static_cast<float>(def->lower);
    d.upperAngle = static_cast<float>(def->upper);
    b2RevoluteJoint *j = static_cast<b2RevoluteJoint *>(w->world.CreateJoint(&d));
    *out = reinterpret_cast<tq_b2_joint *>(j);
    return *out ? TQ_OK : TQ_ERR_BACKEND;
}

double tq_b2_joint_angle(const tq_b2_joint *j)
{
    return reinterpret_cast<const b2RevoluteJoint *>(j)->GetJointAngle();
}

void tq_b2_joint_set_motor_speed(tq_b2_joint *j, double speed)
{
    reinterpret_cast<b2RevoluteJoint *>(j)->SetMotorSpeed(static_cast<float>(speed));
}

void tq_b2_joint_limit_like_23(tq_b2_joint *j, int use)
{
    b2RevoluteJoint *r = reinterpret_cast<b2RevoluteJoint *>(j);
    if (!use) {
        r->EnableLimit(true);
        return;
    }
    // the float comparisons of b2RevoluteJoint::InitVelocityConstraints in 2.3
    float angle = r->GetJointAngle();
    r->EnableLimit(angle <= r->GetLowerLimit() || angle >= r->GetUpperLimit());
}

} // extern "C"
