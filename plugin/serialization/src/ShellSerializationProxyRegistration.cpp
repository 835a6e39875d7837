// Registers the XML proxies of ShellForce and ShellIntegrator when the library is loaded: by
// `import openmm` (its plugins directory holds the kernel library, which links this one), by
// Platform.loadPluginLibrary, or by the Python module.  XmlSerializer then reads and writes them.
#include "ShellForce.h"
#include "ShellForceProxy.h"
#include "ShellIntegrator.h"
#include "ShellIntegratorProxy.h"
#include "internal/ShellVersion.h"
#include "openmm/serialization/SerializationProxy.h"
#include <typeinfo>

using namespace OpenMM;

extern "C" __attribute__((visibility("default"))) void registerOmmCoreShellSerializationProxies() {
    static bool done = false;
    if (!done && OmmCoreShell::builtForThisOpenMM()) {  // internal/ShellVersion.h
        SerializationProxy::registerProxy(typeid(OmmCoreShell::ShellForce), new OmmCoreShell::ShellForceProxy());
        SerializationProxy::registerProxy(typeid(OmmCoreShell::ShellIntegrator), new OmmCoreShell::ShellIntegratorProxy());
        done = true;
    }
}

__attribute__((constructor)) static void registerOnLoad() { registerOmmCoreShellSerializationProxies(); }
